"""The simulated world: N Crazyflies, their firmware, and the aerodynamics between them.

Pure: ``Plant.step(state, setpoints, t_end) -> (state, events)`` takes an explicit
:class:`PlantState` and returns a new one; no clocks, the same state and inputs give the same
result bit for bit (the random generator's state travels in the PlantState).

Time advances on the physics grid t = k / physics_rate_hz. Packets given to ``step`` (the CRTP
packets a vehicle's firmware receives: legacy setpoints, parameter writes, emergency stops,
...; models.plant.firmware_wire decodes them) arrive at the state's time (the shell applies
radio latency by stepping to the delivery time first);
the onboard controller runs every physics_rate / rate_controller.rate_hz steps, the
onboard high-level commander (models.plant.firmware_hl) every physics_rate / 100 steps while
it has priority, the interaction forces are evaluated every physics_rate / aero_rate_hz
steps and held.
"""

from __future__ import annotations

import math
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from models import params as default_params
from models.params import Environment
from models.plant.compiled import BoundFunction, build_aero, build_physics, resolve_backend
from models.plant.events import PlantEvent, collision_events, state_change_events
from models.plant.firmware import COUNTS_FULL_SCALE, hover_ratio
from models.plant.firmware_hl import RATE_HZ as HL_RATE_HZ
from models.plant.firmware_hl import boot_row as boot_hl_row
from models.plant.firmware_hl import yaw_of
from models.plant.firmware_packets import FirmwarePackets, Packet, boot_firmware_row
from models.plant.firmware_toc import rate_mode_params
from models.plant.interactions import CompiledInteraction, InteractionModel
from models.plant.layout import (
    GUST_CHANNELS,
    MODE_LEVEL,
    MODE_LOCKED,
    MODE_OFF,
    MODE_RATE,
    A,
    H,
    U,
    Z,
)
from models.plant.onboard_noise import draws_noise, noise_size
from models.plant.plant_state import PlantState, frozen, segments
from models.plant.settings import PlantSettings
from models.plant.truth import truth_interactions
from models.plant.uncertainty import draw
from models.plant.vehicle import VehicleSpec
from models.rotation import quat_from_yaw_np, rotation_np
from models.state import POS, QUAT, VEL

_U_FRESH = U.index("fresh")
_H_RELAXED = H.index("relaxed")
_BOOT_AGE_S = 1e6  # "no setpoint ever": the watchdog has long expired at boot
_MODE_NAMES = {MODE_OFF: "off", MODE_RATE: "rate", MODE_LEVEL: "level", MODE_LOCKED: "locked"}
__all__ = ["Plant", "PlantState"]


class Plant:
    """N simulated vehicles. ``interactions`` replaces the built-in models when given.

    interactions=None uses the built-ins the settings enable (truth downwash, the
    below-interaction, ground effect). Otherwise each element is a CompiledInteraction (fused
    into the compiled step) or any InteractionModel (numpy, called at aero_rate_hz).

    ``aero_function`` and ``physics_function`` are the casadi functions of models.plant.compiled
    (for inspection and tests; ``step`` calls them through bound buffers); ``backend`` is the
    backend in use ("auto" falls back to "vm" when compiling fails). A Plant holds scratch
    buffers for stepping: use one Plant per thread.
    """

    def __init__(
        self,
        settings: PlantSettings,
        vehicles: Sequence[VehicleSpec],
        interactions: Sequence[InteractionModel] | None = None,
        environment: Environment | None = None,
    ) -> None:
        names = [v.name for v in vehicles]
        if not names:
            raise ValueError("the plant needs at least one vehicle")
        if len(set(names)) != len(names):
            raise ValueError(f"vehicle names must be unique, got {names}")
        self.settings = settings
        self.draw = draw(
            settings.uncertainty,
            settings.seed,
            [v.params for v in vehicles],
            settings.body_drag.linear_n_per_m_s,
            settings.motors.time_constant_s,
        )
        # the world flies the drawn constants; ``nominal_vehicles`` are the ones given
        self.nominal_vehicles = tuple(vehicles)
        self.vehicles = tuple(
            replace(v, params=d.apply(v.params))
            for v, d in zip(vehicles, self.draw.vehicles, strict=True)
        )
        self.names = tuple(names)
        self.index = {name: i for i, name in enumerate(names)}
        self.environment = environment or default_params.environment()
        self.dt = 1.0 / settings.physics_rate_hz
        self.ctrl_every = _ratio(
            settings.physics_rate_hz, settings.firmware.rate_controller.rate_hz
        )
        self.aero_every = _ratio(settings.physics_rate_hz, settings.aero_rate_hz)
        self.hl_every = max(round(settings.physics_rate_hz / HL_RATE_HZ), 1)
        self._firmware = FirmwarePackets(settings.firmware)
        for v in vehicles:
            if settings.floor.enabled and v.initial_position_m[2] < settings.floor.height_m:
                raise ValueError(f"{v.name}: initial position is below the floor")
        models = self.default_interactions() if interactions is None else list(interactions)
        for m in models:
            if not isinstance(m, InteractionModel):
                raise TypeError(f"{m!r} has no wrench(positions, velocities, ...) method")
        self.compiled_models = [m for m in models if isinstance(m, CompiledInteraction)]
        self.user_models = [m for m in models if not isinstance(m, CompiledInteraction)]
        self._bind()

    def default_interactions(self) -> list[CompiledInteraction]:
        """The built-in truth models that the settings enable (models.plant.truth)."""
        return truth_interactions(self.settings, self.vehicles, self.environment, self.draw)

    def _bind(self) -> None:
        n, s = len(self.vehicles), self.settings
        seg = segments(n)
        self._work = np.zeros(seg["all"].stop)  # the state being stepped; z, u, a, g are views
        self._z = self._work[seg["z"]].reshape(n, Z.width)
        self._u = self._work[seg["u"]].reshape(n, U.width)
        self._a = self._work[seg["aero"]].reshape(n, A.width)
        self._h = self._work[seg["hl"]].reshape(n, H.width)
        self._g = self._work[seg["gusts"]]
        self._last: PlantState | None = None  # the state whose content _work holds
        self._z_next = np.zeros((n, Z.width))
        self._g_next = np.zeros(n * n * GUST_CHANNELS)
        self._noise = np.zeros(noise_size(s, n))
        self._rng = np.random.Generator(np.random.PCG64(0))
        self._tick, self._flagged, self._nearest = np.zeros(1), np.zeros(1), np.zeros(1)
        dt_ctrl = self.ctrl_every * self.dt
        physics = build_physics(self.vehicles, s, self.environment.gravity_m_s2, dt_ctrl, self.draw)
        gravity = self.environment.gravity_m_s2
        aero = build_aero(
            self.vehicles, self.compiled_models, s, self.aero_every * self.dt, gravity
        )
        self.aero_function, self.physics_function = aero, physics
        z_args = [self._z, self._u, self._a, self._tick]
        g_args = [self._z, self._g, self._noise]
        backend = resolve_backend(s.backend)
        try:
            self._physics = BoundFunction(physics, z_args, [self._z_next, self._flagged], backend)
            self._aero = BoundFunction(
                aero, g_args, [self._a, self._g_next, self._nearest], backend
            )
        except (OSError, subprocess.CalledProcessError, RuntimeError):
            if s.backend != "auto":
                raise
            backend = "vm"  # "auto": no usable compiler or cache directory
            self._physics = BoundFunction(physics, z_args, [self._z_next, self._flagged], backend)
            self._aero = BoundFunction(
                aero, g_args, [self._a, self._g_next, self._nearest], backend
            )
        self.backend = backend

    # --- state ------------------------------------------------------------------------------

    def initial_state(
        self, airborne: bool = False, params: Mapping[str, float] | None = None
    ) -> PlantState:
        """Vehicles at their initial positions, at rest, motors off and thrust locked.

        ``airborne`` starts them instead hovering (rotors at hover thrust, thrust unlocked, a
        hover setpoint just received), e.g. for tests that start in flight. ``params`` are
        the firmware parameters the vehicles start with: None means as a ground station
        configured them before flying body rates (models.plant.firmware_toc.rate_mode_params:
        roll and pitch in rate mode), which is what in-process users that bypass the radio
        want; models.plant.firmware_toc.boot_params() is a freshly booted firmware (angle
        mode until the ground writes the rate-mode parameters), what the dry-run starts with.
        """
        params = rate_mode_params() if params is None else params
        fw = self.settings.firmware
        n = len(self.vehicles)
        z = np.zeros((n, Z.width))
        gravity = self.environment.gravity_m_s2
        for i, v in enumerate(self.vehicles):
            z[i, Z["x"]][POS] = v.initial_position_m
            z[i, Z["x"]][QUAT] = quat_from_yaw_np(v.initial_yaw_rad)
            z[i, Z.index("yaw_des")] = v.initial_yaw_rad
            boot_firmware_row(z[i], params)
            sag = self.settings.battery_sag
            z[i, Z.index("soc")] = sag.initial_soc if sag.enabled else 1.0
            if airborne:
                hover = v.params.mass_kg * gravity / 4.0
                z[i, Z["motor_n"]] = hover
                z[i, Z["motor_cmd"]] = hover
                counts = min(round(hover_ratio(hover, fw) * COUNTS_FULL_SCALE), 60000)
                z[i, Z.index("sp_ratio")] = counts / COUNTS_FULL_SCALE
                z[i, Z.index("mode")] = MODE_RATE
            else:
                z[i, Z.index("age")] = _BOOT_AGE_S
                z[i, Z.index("locked")] = 1.0
                z[i, Z.index("mode")] = MODE_OFF
                on_floor = v.initial_position_m[2] <= self.settings.floor.height_m + 1e-9
                z[i, Z.index("contact")] = float(self.settings.floor.enabled and on_floor)
        rng = np.random.Generator(np.random.PCG64(self.settings.seed))
        data = np.zeros(segments(n)["all"].stop)
        data[segments(n)["z"]] = z.ravel()
        h = data[segments(n)["hl"]].reshape(n, H.width)
        for row, zi in zip(h, z, strict=True):
            boot_hl_row(row, params["stabilizer.estimator"], yaw_of(zi[Z["x"]][QUAT]))
        return PlantState(0, 0.0, n, frozen(data), rng.bit_generator.state, frozenset())

    def true_states(self, state: PlantState) -> np.ndarray:
        """(N, 13) true states [p, v, q xyzw, w] in vehicle order (a copy)."""
        return np.array(state.z[:, Z["x"]])

    def true_state(self, state: PlantState, vehicle: str) -> np.ndarray:
        """The (13,) true state of one vehicle (a copy)."""
        return np.array(state.z[self.index[vehicle], Z["x"]])

    def rotor_thrusts(self, state: PlantState) -> np.ndarray:
        """(N, 4) rotor thrusts [N], M1..M4."""
        return np.array(state.z[:, Z["motor_n"]])

    def rotor_commands(self, state: PlantState) -> np.ndarray:
        """(N, 4) rotor thrusts [N] the firmware's mixer last commanded (after saturation)."""
        return np.array(state.z[:, Z["motor_cmd"]])

    def firmware_mode(self, state: PlantState, vehicle: str) -> str:
        """ "off", "rate" (flying its setpoints), "level" (commander watchdog) or "locked"
        (emergency stop) as the vehicle's firmware last decided."""
        return _MODE_NAMES[float(state.z[self.index[vehicle], Z.index("mode")])]

    def interaction_wrench(self, state: PlantState) -> tuple[np.ndarray, np.ndarray]:
        """The held interaction force and torque (N, 3) [N, N m], world frame, all models."""
        force = state.aero[:, A["force"]] + state.u[:, U["force"]]
        return force, state.aero[:, A["torque"]] + state.u[:, U["torque"]]

    # --- stepping ---------------------------------------------------------------------------

    def step(
        self,
        state: PlantState,
        packets: Mapping[str, Packet | Sequence[Packet]],
        t_end: float,
    ) -> tuple[PlantState, list[PlantEvent]]:
        """Deliver ``packets`` at state.t_s, then advance to t_end.

        ``packets`` maps a vehicle to one packet its firmware receives, or to a list of them
        in arrival order (models.plant.firmware_packets: a CrtpPacket, or a legacy setpoint's
        payload as bytes or as an object bytes() converts, e.g. drivers.radio.setpoint's
        Setpoint). t_end is rounded down to the physics grid; t_end < state.t_s is an error.
        """
        steps = math.floor((t_end - state.t_s) / self.dt + 1e-6)
        if steps < 0:
            raise ValueError(f"t_end {t_end} is before the state's time {state.t_s}")
        rng = self._rng
        if state is not self._last:
            if state.n != len(self.vehicles):
                raise ValueError(
                    f"a state of {state.n} vehicles for a plant of {len(self.vehicles)}"
                )
            self._work[:] = state.data
            rng.bit_generator.state = state.rng
        self._last = None  # until this call completes, _work holds no finished state
        self._drew = False
        events: list[PlantEvent] = []
        self._deliver(packets, state.t_s, events)
        collisions = state.collisions
        u_fresh, tick, flagged = self._u[:, _U_FRESH], self._tick, self._flagged
        relaxed = self._h[:, _H_RELAXED]
        for k in range(steps):
            index = state.step + k
            if index % self.aero_every == 0:
                collisions = self._aero_tick(rng, index * self.dt, collisions, events)
            hl = index % self.hl_every == 0 and relaxed.any()
            if hl:
                self._high_level_tick(index * self.dt, events)
            tick[0] = 1.0 if index % self.ctrl_every == 0 else 0.0
            self._physics.call()
            if flagged[0]:
                self._report((index + 1) * self.dt, events)
            self._z[:] = self._z_next
            if k == 0 or hl:
                u_fresh[:] = 0.0
        step = state.step + steps
        rng_state = rng.bit_generator.state if self._drew else state.rng
        new = PlantState(
            step, step * self.dt, state.n, frozen(self._work.copy()), rng_state, collisions
        )
        self._last = new
        return new, events

    def _high_level_tick(self, t_s: float, events: list) -> None:
        period = self.hl_every * self.dt
        for name, i in self.index.items():
            row = self._h[i]
            events += self._firmware.high_level.tick(name, row, self._z[i], self._u[i], t_s, period)

    def _deliver(self, packets: Mapping, t_s: float, events: list) -> None:
        for name, got in packets.items():
            i = self.index.get(name)
            if i is None:
                raise KeyError(f"no vehicle named {name!r} in the plant")
            items = got if isinstance(got, list | tuple) else (got,)
            for packet in items:
                events += self._firmware.apply(
                    name, packet, self._z[i], self._u[i], self._h[i], t_s
                )

    def _aero_tick(self, rng, t_s: float, collisions, events: list):
        if draws_noise(self.settings):
            self._noise[:] = rng.standard_normal(self._noise.size)
            self._drew = True
        self._aero.call()
        self._g[:] = self._g_next
        if self.user_models:
            self._user_wrench(t_s, events)
        if self._nearest[0] < self.settings.events.collision_distance_m:
            return self._collisions(t_s, collisions, events)
        return frozenset()

    def _user_wrench(self, t_s: float, events: list) -> None:
        z = self._z
        x = z[:, Z["x"]]
        args = (x[:, POS], x[:, VEL], rotation_np(x[:, QUAT]), z[:, Z["motor_n"]].sum(axis=1))
        n = len(self.vehicles)
        force, torque = np.zeros((n, 3)), np.zeros((n, 3))
        for model in self.user_models:
            f, t = model.wrench(*(np.array(a) for a in args), t_s)
            f, t = np.asarray(f, dtype=float), np.asarray(t, dtype=float)
            if (
                f.shape != (n, 3)
                or t.shape != (n, 3)
                or not (np.isfinite(f).all() and np.isfinite(t).all())
            ):
                detail = (
                    f"{type(model).__name__} returned shapes {f.shape}, {t.shape} "
                    "or non-finite values; ignored"
                )
                events.append(PlantEvent(t_s, "", "bad_interaction", detail))
                continue
            force += f
            torque += t
        self._u[:, U["force"]] = force
        self._u[:, U["torque"]] = torque

    def _collisions(self, t_s: float, previous, events: list):
        positions = self._z[:, Z["x"]][:, POS]
        limit = self.settings.events.collision_distance_m
        pairs, new = collision_events(positions, previous, self.names, limit, t_s)
        events += new
        return pairs

    def _report(self, t_s: float, events: list) -> None:
        events += state_change_events(self._z, self._z_next, self.names, self.settings, t_s)


def _ratio(fast_hz: float, slow_hz: float) -> int:
    ratio = round(fast_hz / slow_hz)
    if ratio < 1 or abs(ratio * slow_hz - fast_hz) > 1e-6 * fast_hz:
        raise ValueError(f"{slow_hz} Hz does not divide the physics rate {fast_hz} Hz")
    return ratio
