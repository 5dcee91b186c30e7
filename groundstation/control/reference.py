"""Per-vehicle references for a formation flight: take off, join the slot, hold, traverse,
hold, leave the slot, land. Pure functions of time.

Phases of each vehicle (times from the start of the flight, shared by the whole team):

1. ``takeoff`` (takeoff_s): first half climbs vertically from the pad to the slot's height,
   second half moves horizontally into the slot (entering the others' downwash from the side).
2. ``settle`` (settle_s): hold the slot.
3. ``traverse``: the slot moves by the vehicle's traverse displacement at a cruise speed of
   speed_m_s with smoothstep velocity ramps of ``ramp_s`` at both ends, so it lasts
   |traverse of the formation| / speed + ramp_s (a vehicle with its own, shorter traverse
   moves slower over the same time).
4. ``hold`` (hold_end_s): hold the end slot.
5. ``land`` (land_s): first half moves horizontally over the landing spot (the pad moved by the
   traverse), second half descends to the pad's height.

Point-to-point moves are minimum-jerk quintics. Positions in the world frame [m], velocities
[m/s].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PHASES = ("takeoff", "settle", "traverse", "hold", "land")
# Peak speed and acceleration of a minimum-jerk move of length L over T: c L / T, c L / T^2.
_MJ_SPEED, _MJ_ACCEL = 1.875, 5.7735


HELD_S = 1e9  # [s] a ReferenceTable holds its end values this far before and after it


class PlanError(ValueError):
    """A reference the vehicles cannot fly (too fast, too hard, or out of bounds)."""


@dataclass(frozen=True)
class Limits:
    """What a reference may ask of a Crazyflie [m/s, m/s^2, m]."""

    max_speed_m_s: float = 1.5
    max_accel_m_s2: float = 4.0
    min_height_m: float = 0.0


@dataclass(frozen=True)
class VehicleReference:
    """The reference of one vehicle; ``sample`` gives positions and velocities at times."""

    vehicle: str
    pad: np.ndarray
    start: np.ndarray
    traverse: np.ndarray
    takeoff_s: float
    settle_s: float
    traverse_s: float
    hold_s: float
    land_s: float
    ramp_s: float

    @property
    def phase_times(self) -> dict[str, tuple[float, float]]:
        """Start and end time of each phase [s]."""
        out, t = {}, 0.0
        lengths = (self.takeoff_s, self.settle_s, self.traverse_s, self.hold_s, self.land_s)
        for name, length in zip(PHASES, lengths, strict=True):
            out[name] = (t, t + length)
            t += length
        return out

    @property
    def duration_s(self) -> float:
        return self.phase_times["land"][1]

    @property
    def end(self) -> np.ndarray:
        """The slot at the end of the traverse [m]."""
        return self.start + self.traverse

    @property
    def landing_spot(self) -> np.ndarray:
        return self.pad + np.r_[self.traverse[:2], 0.0]

    def phase_at(self, t_s: float) -> str:
        """The phase in force at t_s ("done" after landing)."""
        for name, (_, stop) in self.phase_times.items():
            if t_s < stop:
                return name
        return "done"

    def sample(self, times: np.ndarray) -> np.ndarray:
        """Positions and velocities (n, 6) at times (n,) [s], vectorised over the times."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        ph = self.phase_times
        climb_top = np.r_[self.pad[:2], self.start[2]]
        above_spot = np.r_[self.landing_spot[:2], self.end[2]]
        half_up, half_down = 0.5 * self.takeoff_s, 0.5 * self.land_s
        t_land = t - ph["land"][0]
        segments = [
            (t < half_up, lambda: _min_jerk(self.pad, climb_top, t, half_up)),
            (t < ph["takeoff"][1], lambda: _min_jerk(climb_top, self.start, t - half_up, half_up)),
            (t < ph["settle"][1], lambda: _hold(self.start, t)),
            (t < ph["traverse"][1], lambda: self._traverse(t - ph["traverse"][0])),
            (t < ph["hold"][1], lambda: _hold(self.end, t)),
            (t_land < half_down, lambda: _min_jerk(self.end, above_spot, t_land, half_down)),
            (
                np.ones_like(t, dtype=bool),
                lambda: _min_jerk(above_spot, self.landing_spot, t_land - half_down, half_down),
            ),
        ]
        out = np.empty((t.size, 6))
        todo = np.ones(t.size, dtype=bool)
        for mask, value in segments:
            take = todo & mask
            if np.any(take):
                out[take] = value()[take]
                todo &= ~take
        return out

    def _traverse(self, tau: np.ndarray) -> np.ndarray:
        length = float(np.linalg.norm(self.traverse))
        if length == 0.0:
            return _hold(self.start, tau)
        direction = self.traverse / length
        speed = length / (self.traverse_s - self.ramp_s)
        s, v = _ramped_distance(tau, self.traverse_s, self.ramp_s, speed)
        return np.hstack([self.start + s[:, None] * direction, v[:, None] * direction])

    def check(self, limits: Limits) -> None:
        """Raise PlanError when a phase asks more than the limits."""
        moves = (
            ("take-off climb", self.start[2] - self.pad[2], 0.5 * self.takeoff_s),
            ("take-off join", np.linalg.norm(self.start[:2] - self.pad[:2]), 0.5 * self.takeoff_s),
            (
                "landing move",
                np.linalg.norm(self.landing_spot[:2] - self.end[:2]),
                0.5 * self.land_s,
            ),
            ("landing descent", self.end[2] - self.pad[2], 0.5 * self.land_s),
        )
        for phase, dist, dur in moves:
            speed, accel = _MJ_SPEED * abs(dist) / dur, _MJ_ACCEL * abs(dist) / dur**2
            if speed > limits.max_speed_m_s or accel > limits.max_accel_m_s2:
                raise PlanError(
                    f"{self.vehicle}: {phase} of {abs(dist):.2f} m in {dur:.2f} s needs "
                    f"{speed:.2f} m/s and {accel:.2f} m/s^2 (limits {limits.max_speed_m_s} m/s, "
                    f"{limits.max_accel_m_s2} m/s^2)"
                )
        length = float(np.linalg.norm(self.traverse))
        cruise = length / (self.traverse_s - self.ramp_s) if length > 0.0 else 0.0
        if cruise > limits.max_speed_m_s:
            raise PlanError(
                f"{self.vehicle}: traverse at {cruise:.2f} m/s exceeds {limits.max_speed_m_s} m/s"
            )
        lowest = min(self.start[2], self.end[2])
        if lowest < limits.min_height_m:
            raise PlanError(
                f"{self.vehicle}: slot at {lowest:.2f} m is below the minimum "
                f"height {limits.min_height_m} m"
            )


def _hold(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.hstack([np.tile(p, (t.size, 1)), np.zeros((t.size, 3))])


def _min_jerk(p0: np.ndarray, p1: np.ndarray, t: np.ndarray, duration: float) -> np.ndarray:
    s = np.clip(t / duration, 0.0, 1.0)[:, None]
    shape = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    rate = (30.0 * s * s - 60.0 * s**3 + 30.0 * s**4) / duration
    return np.hstack([p0 + (p1 - p0) * shape, (p1 - p0) * rate])


def _ramped_distance(tau, total: float, ramp: float, speed: float):
    """Distance and speed at tau of a cruise at ``speed`` with smoothstep ramps of ``ramp``."""
    tau = np.clip(tau, 0.0, total)
    u_up = np.clip(tau / ramp, 0.0, 1.0)
    u_down = np.clip((total - tau) / ramp, 0.0, 1.0)
    up_s = speed * ramp * (u_up**3 - 0.5 * u_up**4)
    down_s = speed * (total - ramp) - speed * ramp * (u_down**3 - 0.5 * u_down**4)
    cruise_s = speed * (tau - 0.5 * ramp)
    s = np.where(tau < ramp, up_s, np.where(tau <= total - ramp, cruise_s, down_s))
    v = speed * np.where(
        tau < ramp,
        u_up * u_up * (3 - 2 * u_up),
        np.where(tau <= total - ramp, 1.0, u_down * u_down * (3 - 2 * u_down)),
    )
    return s, v


def team_references(config) -> dict[str, VehicleReference]:
    """One reference per vehicle of a FlightConfig (groundstation.config)."""
    traj = config.trajectory
    return {
        name: VehicleReference(
            vehicle=name,
            pad=np.asarray(config.vehicles[name].pad_m, dtype=float),
            start=np.asarray(config.start_position(name), dtype=float),
            traverse=np.asarray(config.traverse_of(name), dtype=float),
            takeoff_s=traj.takeoff_s,
            settle_s=traj.settle_s,
            traverse_s=traj.traverse_s,
            hold_s=traj.hold_end_s,
            land_s=traj.land_s,
            ramp_s=traj.ramp_s,
        )
        for name in config.vehicle_names
    }


@dataclass(frozen=True)
class ReferenceTable:
    """A reference tabulated for control loops and read by linear interpolation.

    Sampled on a fine grid (``dt``: the references are smooth, so at 1 ms the interpolation
    error is below a micrometre), then thinned: a grid point whose neighbours and itself lie
    on one line (second difference under ``LINEAR_TOL`` in every column) adds nothing to the
    interpolation and is dropped, except one every ``KNOT_EVERY_S``. The holds and the
    cruise are straight lines, so a flight's table grows with its manoeuvres, not its
    length (the tight I-stack with its hold stretched to 1 h, at 2 ms: 8113 knots, 0.4 MiB,
    against 1.8 million grid points, 83 MiB). The grid is sampled ``CHUNK_S`` at a time, so
    the whole grid never exists either (building it peaked at 347 MiB, now 14 MiB)."""

    times: np.ndarray  # (k,) knot times [s], increasing, from 0
    values: np.ndarray  # (k, 6) [p, v] at the knots [m, m/s, world]
    _knots: np.ndarray = field(init=False, repr=False, compare=False)
    _values: np.ndarray = field(init=False, repr=False, compare=False)
    _slopes: np.ndarray = field(init=False, repr=False, compare=False)

    LINEAR_TOL = 1e-12  # [m, m/s] per grid step squared: rounding, not curvature
    KNOT_EVERY_S = 1.0  # bounds what sub-tolerance curvature could add up to: ~1e-7 m at 1 ms
    CHUNK_S = 10.0

    @classmethod
    def of(
        cls, reference: VehicleReference, dt: float = 1e-3, margin_s: float = 2.0
    ) -> ReferenceTable:
        n = np.arange(0.0, reference.duration_s + margin_s, dt).size  # the grid t_i = i dt
        every = max(round(cls.KNOT_EVERY_S / dt), 1)
        chunk = max(round(cls.CHUNK_S / dt), 1)
        times, values = [], []
        for a in range(0, n, chunk):
            b = min(a + chunk, n)
            lo, hi = max(a - 1, 0), min(b + 1, n)
            index = np.arange(lo, hi)
            v = reference.sample(index * dt)
            keep = np.ones(index.size, dtype=bool)
            curved = np.any(np.abs(v[:-2] - 2.0 * v[1:-1] + v[2:]) > cls.LINEAR_TOL, axis=1)
            keep[1:-1] = curved | (index[1:-1] % every == 0)
            keep &= (index >= a) & (index < b)
            keep |= (index == 0) | (index == n - 1)
            times.append(index[keep] * dt)
            values.append(v[keep])
        return cls(np.concatenate(times), np.concatenate(values))

    def __post_init__(self) -> None:
        # held beyond the table: a flat segment each side out to HELD_S, so that reading
        # needs no clipping (the loop reads a horizon every tick)
        knots = np.r_[-HELD_S, self.times, HELD_S]
        values = np.vstack([self.values[:1], self.values, self.values[-1:]])
        object.__setattr__(self, "_knots", knots)
        object.__setattr__(self, "_slopes", np.vstack([np.diff(values, axis=0)
                                                       / np.diff(knots)[:, None],
                                                       np.zeros((1, 6))]))  # fmt: skip
        object.__setattr__(self, "_values", values)

    def sample(self, times: np.ndarray) -> np.ndarray:
        """Positions and velocities (n, 6) at times (n,) [s]; held beyond the table."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        i = self._knots.searchsorted(t, side="right") - 1
        return self._values[i] + self._slopes[i] * (t - self._knots[i])[:, None]
