"""Training samples for the KNODE-DW residual from flight logs (any simulated or real flight).

Every vehicle's states are resampled to a common grid of period dt (linear interpolation of
position, velocity and body rates; normalised linear interpolation of the sign-aligned
quaternion; grid points further than ``max_gap_s`` from a logged state are invalid). The
input of an interval [t_k, t_k+1] is the time average of what the vehicle applied of the
logged commands (held from their time stamps; by default the thrust through the first-order
motor lag of the vehicle parameters, see :class:`ActuatorModel`), which is exact for the
piecewise-constant input an RK4 step assumes when the input is slower than dt and the best
constant otherwise. Without the motor lag the closed loop makes the logged thrust lead the
applied thrust, and a residual fitted to one-step errors learns a destabilising dependence on
the vertical velocity instead of the downwash.

A sample is (x_k, u_k, x_k+1) of a learning vehicle with the states of every other vehicle
at t_k (sources; the model propagates them at constant velocity over the step and the pair
gate removes those not above). Units SI, world frame, quaternions xyzw.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from groundstation.control.settings import NOMINAL_COMMAND_DELAY_S, NOMINAL_MOTOR_LAG_S
from models import params
from models.downwash import flow_frame_np, pair_force_np
from models.flightlog import FlightLog, read_flight_log
from models.params import DownwashParams
from models.rotation import rotation_np

SOURCE_PREFERENCE = ("plant", "mocap", "replay")
MIN_ALTITUDE_M = 0.25  # below this ground effect and the floor dominate (z of the world)


@dataclass(frozen=True)
class Track:
    """One vehicle on the common grid: x (n, 13), u (n, 4) interval-average commands."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    valid: np.ndarray  # (n,) state known at t_k and command known over [t_k, t_k+1]
    state_valid: np.ndarray  # (n,) state known at t_k (enough for a source vehicle)
    has_rates: bool
    mass_kg: float


@dataclass(frozen=True)
class Samples:
    """One-step samples (numpy); K = number of other vehicles (sources)."""

    t: np.ndarray  # (n,) time of x0 [s]
    vehicle: np.ndarray  # (n,) str, the learning vehicle
    x0: np.ndarray  # (n, 13)
    u: np.ndarray  # (n, 4)
    x1: np.ndarray  # (n, 13)
    top_p: np.ndarray  # (n, K, 3)
    top_v: np.ndarray  # (n, K, 3)
    top_q: np.ndarray  # (n, K, 4)
    top_mask: np.ndarray  # (n, K) 1 where the source's state is known
    mass: np.ndarray  # (n,)
    dt: np.ndarray  # (n,)
    flight: np.ndarray  # (n,) str, the flight directory name
    has_rates: np.ndarray  # (n,) bool: x0/x1 carry measured body rates
    thrust_bias_n: np.ndarray  # (n,) [N] added to u's thrust: the vehicle's thrust-map error

    def __len__(self) -> int:
        return int(self.x0.shape[0])

    def select(self, keep: np.ndarray) -> Samples:
        return Samples(**{f.name: getattr(self, f.name)[keep] for f in fields(self)})


def concat(parts: list[Samples]) -> Samples:
    """Concatenate samples, padding the source axis with absent (masked) sources."""
    k = max(p.top_p.shape[1] for p in parts)

    def pad(a, fill):
        extra = k - a.shape[1]
        if extra == 0:
            return a
        shape = (a.shape[0], extra, *a.shape[2:])
        return np.concatenate([a, np.broadcast_to(fill, shape)], axis=1)

    out = {}
    for f in fields(Samples):
        arrays = [getattr(p, f.name) for p in parts]
        if f.name == "top_q":
            arrays = [pad(a, np.array([0.0, 0.0, 0.0, 1.0])) for a in arrays]
        elif f.name in ("top_p", "top_v", "top_mask"):
            arrays = [pad(a, 0.0) for a in arrays]
        out[f.name] = np.concatenate(arrays, axis=0)
    return Samples(**out)


def choose_source(log: FlightLog, vehicle: str, source: str | None) -> str:
    found = log.sources(vehicle)
    if source is not None:
        if source not in found:
            raise ValueError(f"{log.directory}: {vehicle} has no {source!r} states ({found})")
        return source
    for s in SOURCE_PREFERENCE:
        if s in found:
            return s
    if not found:
        raise ValueError(f"{log.directory}: {vehicle} has no states")
    return found[0]


def sample_period(log: FlightLog, vehicle: str, source: str) -> float:
    """The log's sample period [s]: meta ``sample_period_s`` or the median state interval."""
    if "sample_period_s" in log.meta:
        return float(log.meta["sample_period_s"])
    t, _ = log.states(vehicle, source)
    return float(np.median(np.diff(np.unique(t))))


def _interp_states(t, x, grid, max_gap_s):
    order = np.argsort(t, kind="stable")
    t, x = t[order], x[order].copy()
    q = x[:, 6:10]
    flips = np.cumsum(np.r_[0, np.sum(q[1:] * q[:-1], axis=1) < 0]) % 2 == 1
    q[flips] *= -1.0
    out = np.stack([np.interp(grid, t, x[:, i]) for i in range(13)], axis=-1)
    out[:, 6:10] /= np.linalg.norm(out[:, 6:10], axis=1, keepdims=True)
    idx = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
    gap = t[idx] - t[idx - 1]
    near = np.minimum(np.abs(grid - t[idx - 1]), np.abs(t[idx] - grid))
    valid = (grid >= t[0]) & (grid <= t[-1]) & ((gap <= max_gap_s) | (near <= 1e-9))
    return out, valid


def _average_commands(tu, u, grid, dt, max_gap_s):
    """Mean of the zero-order-held commands over each [grid_k, grid_k + dt]."""
    order = np.argsort(tu, kind="stable")
    tu, u = tu[order], u[order]
    cum = np.r_[np.zeros((1, 4)), np.cumsum(u[:-1] * np.diff(tu)[:, None], axis=0)]

    def integral(t):
        j = np.clip(np.searchsorted(tu, t, side="right") - 1, 0, len(tu) - 1)
        return cum[j] + u[j] * (t - tu[j])[:, None], t - tu[j]

    left, _ = integral(grid)
    right, staleness = integral(grid + dt)
    valid = (grid >= tu[0]) & (staleness <= max_gap_s)
    return (right - left) / dt, valid


@dataclass(frozen=True)
class ActuatorModel:
    """What the vehicle applies of a logged command: every channel ``latency_s`` later, the
    thrust through a first-order motor lag of ``motor_time_constant_s`` (0: none) [s]."""

    latency_s: float = 0.0
    motor_time_constant_s: float = 0.0

    def applied(self, tu: np.ndarray, u: np.ndarray, step_s: float = 1e-3):
        """Piecewise-constant applied input on a fine grid: (times (m,), inputs (m, 4))."""
        if self.latency_s == 0.0 and self.motor_time_constant_s == 0.0:
            return tu, u
        order = np.argsort(tu, kind="stable")
        tu, u = tu[order] + self.latency_s, u[order]
        t = np.arange(tu[0], tu[-1] + step_s, step_s)
        held = u[np.clip(np.searchsorted(tu, t, side="right") - 1, 0, len(tu) - 1)].copy()
        if self.motor_time_constant_s > 0.0:
            a = np.exp(-step_s / self.motor_time_constant_s)
            y = np.empty(t.size + 1)
            y[0] = held[0, 0]
            for k in range(t.size):  # exact response to the held command over each step
                y[k + 1] = a * y[k] + (1.0 - a) * held[k, 0]
            held[:, 0] = 0.5 * (y[:-1] + y[1:])
        return t, held


DEFAULT_COMMAND_LATENCY_S = NOMINAL_COMMAND_DELAY_S  # logged command to motor command


def default_actuator() -> ActuatorModel:
    """The ground's nominal actuator (groundstation.control.settings): 10 ms from logging a
    command to the motors, its nominal motor lag; never the plant's (unknown) constants."""
    return ActuatorModel(DEFAULT_COMMAND_LATENCY_S, NOMINAL_MOTOR_LAG_S)


def resample_flight(
    log: FlightLog,
    dt: float,
    source: str | None = None,
    max_gap_s: float | None = None,
    actuator: ActuatorModel | None = None,
) -> dict[str, Track]:
    """Every vehicle with states and commands, on one grid of period dt. The input of an
    interval is the average of what ``actuator`` (default: :func:`default_actuator`) says the
    vehicle applied."""
    actuator = actuator if actuator is not None else default_actuator()
    gap = max_gap_s if max_gap_s is not None else max(2.5 * dt, 0.03)
    vehicles = [v for v in log.vehicles() if log.sources(v)]
    starts, ends, data = [], [], {}
    for v in vehicles:
        t, x = log.states(v, choose_source(log, v, source))
        data[v] = (t, x)
        starts.append(t.min())
        ends.append(t.max())
    if not data:
        return {}
    grid = np.arange(min(starts), max(ends) + 0.5 * dt, dt)
    tracks = {}
    default_mass = params.crazyflie().mass_kg
    for v, (t, x) in data.items():
        xg, valid = _interp_states(t, x, grid, gap)
        tu, u = log.commands(v)
        if tu.size >= 2:
            _, uvalid = _average_commands(tu, u, grid, dt, gap)
            ug, _ = _average_commands(*actuator.applied(tu, u), grid, dt, gap)
        else:
            ug, uvalid = np.zeros((grid.size, 4)), np.zeros(grid.size, dtype=bool)
        mass = float(log.meta.get("vehicles", {}).get(v, {}).get("mass_kg", default_mass))
        has_rates = bool(np.any(x[:, 10:13] != 0.0))
        tracks[v] = Track(grid, xg, ug, valid & uvalid, valid, has_rates, mass)
    return tracks


def flight_samples(
    log: FlightLog,
    dt: float,
    source: str | None = None,
    vehicles: list[str] | None = None,
    min_gate: float = 1e-6,
    min_altitude_m: float = MIN_ALTITUDE_M,
    actuator: ActuatorModel | None = None,
    dw: DownwashParams | None = None,
    remove_thrust_bias: bool = False,
) -> Samples | None:
    """One-step samples of the learning vehicles of one flight (default: every vehicle that is
    ever below another); only samples with a pair gate above ``min_gate`` are kept, the others
    carry no information about the residual, and only above ``min_altitude_m`` (ground effect
    and floor contact are not downwash). ``dw``: the constants whose gates decide (default:
    the controller set). ``remove_thrust_bias``: add to each vehicle's thrust the force its
    thrust map misses, measured where no jet reaches it (:func:`thrust_bias_m_s2`), so that a
    residual does not learn one vehicle's rotors as downwash."""
    tracks = resample_flight(log, dt, source, actuator=actuator)
    dw = dw or params.downwash("controller")
    parts = []
    for v, tr in tracks.items():
        if vehicles is not None and v not in vehicles:
            continue
        others = [o for o in tracks if o != v]
        if not others:
            continue
        ok = tr.valid[:-1] & tr.valid[1:]
        top_x = np.stack([tracks[o].x for o in others], axis=1)[:-1]  # (n-1, K, 13)
        top_ok = np.stack([tracks[o].state_valid for o in others], axis=1)[:-1]
        ff = flow_frame_np(
            tr.x[:-1, None, 0:3], tr.x[:-1, None, 3:6], top_x[..., 0:3],
            rotation_np(top_x[..., 6:10]), dw,
        )  # fmt: skip
        g = np.where(top_ok, ff.gate, 0.0).sum(axis=1)
        high = tr.x[:-1, 2] >= min_altitude_m
        keep = ok & (g > min_gate) & high
        n = int(keep.sum())
        if n == 0:
            continue
        bias = 0.0
        if remove_thrust_bias:
            force = pair_force_np(
                tr.x[:-1, None, 0:3], tr.x[:-1, None, 3:6], top_x[..., 0:3],
                rotation_np(top_x[..., 6:10]), dw,
            )  # fmt: skip
            jet = np.linalg.norm(np.where(top_ok[..., None], force, 0.0).sum(axis=1), axis=1)
            clear = ok & (jet < CLEAR_M_S2 * tr.mass_kg) & high & np.all(top_ok, axis=1)
            bias = thrust_bias_m_s2(tr, clear, dt, log.directory.name, v)
        u = tr.u[:-1][keep].copy()
        u[:, 0] += tr.mass_kg * bias
        parts.append(
            Samples(
                t=tr.t[:-1][keep],
                vehicle=np.full(n, v),
                x0=tr.x[:-1][keep],
                u=u,
                x1=tr.x[1:][keep],
                top_p=top_x[keep][..., 0:3],
                top_v=top_x[keep][..., 3:6],
                top_q=top_x[keep][..., 6:10],
                top_mask=top_ok[keep].astype(float),
                mass=np.full(n, tr.mass_kg),
                dt=np.full(n, dt),
                flight=np.full(n, log.directory.name),
                has_rates=np.full(n, tr.has_rates),
                thrust_bias_n=np.full(n, tr.mass_kg * bias),
            )
        )
    return concat(parts) if parts else None


MIN_CLEAR_SAMPLES = 50
"""Samples out of every jet a thrust-bias estimate needs (0.5-2 s of flight)."""
CLEAR_M_S2 = 0.05
"""Out of every jet: the DW model (the constants the residual completes) puts less than this
acceleration [m/s^2] on the vehicle (0.5 % of g; its gate reaches 1 m, far past the jet)."""


def thrust_bias_m_s2(tr: Track, clear: np.ndarray, dt: float, flight: str, vehicle: str) -> float:
    """The mean vertical acceleration [m/s^2] the nominal model misses on the samples
    ``clear`` of one vehicle (airborne, no jet on it: under :data:`CLEAR_M_S2` of modelled
    DW): measured (v_z(k+1) - v_z(k)) / dt against the applied thrust along the body z axis
    over the mass, minus gravity. Where no downwash acts this is the thrust map's error (rotor
    gains, mass), turbulence and differencing noise averaging out; too few such samples are a
    ValueError."""
    if int(clear.sum()) < MIN_CLEAR_SAMPLES:
        raise ValueError(
            f"{flight}: {vehicle} has {int(clear.sum())} samples out of every jet (needs "
            f"{MIN_CLEAR_SAMPLES}) to measure its thrust bias"
        )
    x0, x1 = tr.x[:-1][clear], tr.x[1:][clear]
    q = 0.5 * (x0[:, 6:10] + x1[:, 6:10])  # (x, y, z, w)
    up = 1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2)  # world z of the body z axis
    measured = (x1[:, 5] - x0[:, 5]) / dt
    modelled = tr.u[:-1][clear, 0] * up / tr.mass_kg - params.environment().gravity_m_s2
    return float(np.mean(measured - modelled))


def load_samples(
    directories: list[str | Path],
    dt: float | None = None,
    source: str | None = None,
    min_altitude_m: float = MIN_ALTITUDE_M,
    actuator: ActuatorModel | None = None,
    dw: DownwashParams | None = None,
    remove_thrust_bias: bool = False,
) -> tuple[Samples, dict[str, float]]:
    """Samples of several flights; returns them and the sample period used per flight."""
    parts, periods = [], {}
    for d in directories:
        log = read_flight_log(d)
        if dt is None:
            v = next(v for v in log.vehicles() if log.sources(v))
            period = sample_period(log, v, choose_source(log, v, source))
        else:
            period = dt
        s = flight_samples(log, period, source, min_altitude_m=min_altitude_m, actuator=actuator,
                           dw=dw, remove_thrust_bias=remove_thrust_bias)  # fmt: skip
        periods[str(d)] = period
        if s is not None:
            parts.append(s)
    if not parts:
        raise ValueError(f"no downwash samples in {[str(d) for d in directories]}")
    return concat(parts), periods
