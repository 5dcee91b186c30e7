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

from dataclasses import dataclass

import numpy as np

PHASES = ("takeoff", "settle", "traverse", "hold", "land")
# Peak speed and acceleration of a minimum-jerk move of length L over T: c L / T, c L / T^2.
_MJ_SPEED, _MJ_ACCEL = 1.875, 5.7735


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
    """A reference tabulated on a fine grid and read by linear interpolation: the fast form
    for control loops (the references are smooth, so at 1 ms the interpolation error is
    below a micrometre)."""

    t0: float
    dt: float
    values: np.ndarray  # (n, 6) [p, v] on the grid

    @classmethod
    def of(
        cls, reference: VehicleReference, dt: float = 1e-3, margin_s: float = 2.0
    ) -> ReferenceTable:
        grid = np.arange(0.0, reference.duration_s + margin_s, dt)
        return cls(0.0, dt, reference.sample(grid))

    def sample(self, times: np.ndarray) -> np.ndarray:
        """Positions and velocities (n, 6) at times (n,) [s]; held beyond the table.

        A horizon t0 + k step with step a multiple of the grid is read as two strided slices
        (a few microseconds); other times are interpolated one by one."""
        t = np.atleast_1d(np.asarray(times, dtype=float)) - self.t0
        fast = self._strided(t)
        return fast if fast is not None else self._general(t)

    def _strided(self, t: np.ndarray) -> np.ndarray | None:
        n, last = t.size, self.values.shape[0] - 1
        if n < 2:
            return None
        stride = (t[1] - t[0]) / self.dt
        k = round(stride)
        x0 = t[0] / self.dt
        i0 = int(x0) if x0 >= 0.0 else -1
        end = i0 + k * (n - 1) + 1
        if k < 1 or abs(stride - k) > 1e-6 or i0 < 0 or end >= last:
            return None
        if abs((t[-1] - t[0]) / self.dt - k * (n - 1)) > 1e-6:
            return None
        f = x0 - i0
        return self.values[i0:end:k] * (1.0 - f) + self.values[i0 + 1 : end + 1 : k] * f

    def _general(self, t: np.ndarray) -> np.ndarray:
        x = np.clip(t / self.dt, 0.0, self.values.shape[0] - 1.0)
        i = np.minimum(x.astype(int), self.values.shape[0] - 2)
        frac = (x - i)[:, None]
        return self.values[i] * (1.0 - frac) + self.values[i + 1] * frac
