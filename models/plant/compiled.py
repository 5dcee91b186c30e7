"""The plant's compiled step: casadi functions over all vehicles, called through buffers.

Two functions, built once per plant from its vehicles and settings:

- ``aero(Z, G, n) -> (A, G', nearest)``: the compiled interaction models on every vehicle
  (with the pair turbulence G, unit-variance OU values per ordered pair, advanced by one aero
  period with the standard normals n: G' = phi G + sqrt(1 - phi^2) n, phi =
  exp(-dt_aero / tau)); ``nearest`` the smallest distance between two vehicles;
- ``physics(Z, U, A, tick) -> (Z', events)``: one physics step of every vehicle: firmware,
  rotors, RK4, floor; ``events`` the number of vehicles whose event flag is set.

Arrays are float64 numpy arrays bound once to casadi FunctionBuffers, so a call costs a few
microseconds on top of the arithmetic. The "vm" backend runs casadi's virtual machine; "jit"
generates C, compiles it with the system compiler into a shared library in the project's one
compile cache (models/ccache.py, keyed by the hash of the source; first use of a configuration
takes seconds, later ones load it), and calls that.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from models import ccache
from models.plant.battery_sag import sagged_rotors_sym
from models.plant.firmware import firmware_sym
from models.plant.interactions import BodySym, CompiledInteraction, team_wrench_sym
from models.plant.layout import GUST_CHANNELS, A, U, Z
from models.plant.onboard_noise import (
    ambient_force,
    ambient_index,
    gust_decay,
    gyro_error_sym,
    noise_size,
)
from models.plant.rigid_body import floor_contact_sym, step_sym
from models.plant.settings import PlantSettings
from models.plant.uncertainty import PlantDraw, nominal_draw
from models.plant.vehicle import VehicleSpec
from models.rotation import rotation_ca

_FAR_M = 1e9  # nearest-neighbour distance reported for a single vehicle


def _fields(flat: ca.SX, layout, i: int) -> dict[str, ca.SX]:
    base = i * layout.width
    return {name: flat[base + s.start : base + s.stop] for name, s in layout.slices.items()}


def _assemble(values: dict[str, ca.SX], layout) -> ca.SX:
    return ca.vertcat(*[values[name] for name in layout.slices])


def build_aero(
    vehicles: Sequence[VehicleSpec],
    models: Sequence[CompiledInteraction],
    settings: PlantSettings,
    dt_aero: float,
    gravity: float = 9.81,
) -> ca.Function:
    """The aero function (module docstring) for these vehicles and compiled models."""
    n = len(vehicles)
    z = ca.SX.sym("Z", n * Z.width)
    g = ca.SX.sym("G", n * n * GUST_CHANNELS)
    noise = ca.SX.sym("n", noise_size(settings, n))
    cols = [_fields(z, Z, i) for i in range(n)]
    bodies = [
        BodySym(
            c["x"][0:3], c["x"][3:6], rotation_ca(c["x"][6:10]), ca.sum1(c["motor_n"]), v.params
        )
        for c, v in zip(cols, vehicles, strict=True)
    ]
    turbulence = settings.turbulence.enabled
    wrenches = team_wrench_sym(models, bodies, g if turbulence else None)
    out = []
    for i, (force, torque) in enumerate(wrenches):
        nearest = ca.DM(_FAR_M)
        for j in range(n):
            if j != i:
                dp = bodies[i].p - bodies[j].p
                nearest = ca.fmin(nearest, ca.sqrt(ca.dot(dp, dp)))
        if settings.ambient.enabled:
            force = force + ambient_force(g[ambient_index(i, n)], settings.ambient)
        gyro = ca.SX.zeros(3)
        if settings.imu.enabled:
            k = n * n * GUST_CHANNELS + 3 * i
            weight = vehicles[i].params.mass_kg * gravity
            gyro = gyro_error_sym(noise[k : k + 3], bodies[i].thrust, weight, settings.imu)
        values = {"force": force, "torque": torque, "nearest": nearest, "gyro": gyro}
        out.append(_assemble(values, A))
    phi = ca.DM(gust_decay(settings, n, dt_aero))
    gust_noise = noise[: n * n * GUST_CHANNELS]
    advance = turbulence or settings.ambient.enabled
    g_next = phi * g + ca.sqrt(1.0 - phi * phi) * gust_noise if advance else g
    nearest = ca.mmin(ca.vertcat(*[o[A.index("nearest")] for o in out]))
    return ca.Function("plant_aero", [z, g, noise], [ca.vertcat(*out), g_next, nearest])


def build_physics(
    vehicles: Sequence[VehicleSpec],
    settings: PlantSettings,
    gravity: float,
    dt_ctrl: float,
    draw: PlantDraw | None = None,
) -> ca.Function:
    """The physics function (module docstring) for these vehicles; ``draw`` their true
    motor lags, thrust gains and drag (models.plant.uncertainty; None: the nominal ones)."""
    n = len(vehicles)
    if draw is None:
        params = [v.params for v in vehicles]
        draw = nominal_draw(
            params, settings.body_drag.linear_n_per_m_s, settings.motors.time_constant_s
        )
    dt = 1.0 / settings.physics_rate_hz
    z = ca.SX.sym("Z", n * Z.width)
    u = ca.SX.sym("U", n * U.width)
    a = ca.SX.sym("A", n * A.width)
    tick = ca.SX.sym("tick")
    out = []
    for i, (spec, true) in enumerate(zip(vehicles, draw.vehicles, strict=True)):
        zc, uc, ac = _fields(z, Z, i), _fields(u, U, i), _fields(a, A, i)
        new = firmware_sym(zc, uc, tick, spec, settings.firmware, dt, dt_ctrl, ac["gyro"])
        target = new["motor_cmd"] * ca.DM(true.thrust_gain)  # the firmware's map is nominal
        soc = zc["soc"]
        if settings.battery_sag.enabled:
            fw = settings.firmware
            full = fw.thrust_max_per_motor_n * ca.DM(true.thrust_gain)
            target, soc = sagged_rotors_sym(
                zc["soc"], ca.sum1(zc["motor_n"]), target, full, fw.battery_compensated,
                settings.battery_sag, dt,
            )  # fmt: skip
        x, motors = step_sym(
            zc["x"],
            zc["motor_n"],
            target,
            ac["force"] + uc["force"],
            ac["torque"] + uc["torque"],
            spec,
            true.motor_time_constant_s,
            true.body_drag,
            gravity,
            dt,
        )
        contact, impact = ca.DM(0.0), ca.DM(0.0)
        if settings.floor.enabled:
            x, contact, impact = floor_contact_sym(x, settings.floor.height_m)
        changed = (
            (new["mode"] != zc["mode"])
            + (contact > zc["contact"])
            + (new["crashed"] > zc["crashed"])
        )
        new.update(x=x, motor_n=motors, contact=contact, impact=impact, soc=soc)
        new["event"] = ca.fmin(changed, 1.0)
        out.append(_assemble(new, Z))
    events = ca.sum1(ca.vertcat(*[o[Z.index("event")] for o in out]))
    return ca.Function("plant_physics", [z, u, a, tick], [ca.vertcat(*out), events])


class BoundFunction:
    """A casadi Function bound to fixed numpy arrays: ``call()`` evaluates in place."""

    def __init__(
        self,
        function: ca.Function,
        args: Sequence[np.ndarray],
        results: Sequence[np.ndarray],
        backend: str = "vm",
    ) -> None:
        if backend == "jit":
            function = compile_function(function)
        self.function = function
        self._arrays = [*args, *results]  # the buffers hold raw pointers into these
        self._buffer, self.call = function.buffer()
        for k, arr in enumerate(args):
            self._buffer.set_arg(k, memoryview(_flat(arr, function.nnz_in(k))))
        for k, arr in enumerate(results):
            self._buffer.set_res(k, memoryview(_flat(arr, function.nnz_out(k))))


def compiler_available() -> bool:
    """Whether the "jit" backend can work here (a C compiler on PATH)."""
    return ccache.compiler() is not None


def resolve_backend(backend: str) -> str:
    """ "auto" -> "jit" when a C compiler is available, else "vm"."""
    if backend == "auto":
        return "jit" if compiler_available() else "vm"
    return backend


PLANT_FLAGS = ("-O1",)  # the plant's functions are large and straight-line: -O1 builds fast


def default_cache_dir() -> Path:
    """Where compiled plant libraries are kept: the shared cache of models/ccache.py."""
    return ccache.cache_dir()


def compile_function(function: ca.Function, cache_dir: Path | None = None) -> ca.Function:
    """The same function generated to C, compiled once per source hash, loaded back (the
    shared cache of models/ccache.py; a failed build raises ccache.CompileError)."""
    return ccache.load_compiled(function, PLANT_FLAGS, cache_dir)


def _flat(arr: np.ndarray, size: int) -> np.ndarray:
    if arr.dtype != np.float64 or not arr.flags.c_contiguous or arr.size != size:
        raise ValueError(f"buffer must be a contiguous float64 array of {size} values")
    return arr.reshape(-1)
