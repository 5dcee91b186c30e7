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
        """Positions and velocities (n, 6) at times (n,) [s]."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return np.stack([self._at(float(t)) for t in times])

    def _at(self, t: float) -> np.ndarray:
        ph = self.phase_times
        climb_top = np.r_[self.pad[:2], self.start[2]]
        above_spot = np.r_[self.landing_spot[:2], self.end[2]]
        half_up, half_down = 0.5 * self.takeoff_s, 0.5 * self.land_s
        if t < half_up:
            return _min_jerk(self.pad, climb_top, max(t, 0.0), half_up)
        if t < ph["takeoff"][1]:
            return _min_jerk(climb_top, self.start, t - half_up, half_up)
        if t < ph["settle"][1]:
            return _hold(self.start)
        if t < ph["traverse"][1]:
            return self._traverse_at(t - ph["traverse"][0])
        if t < ph["hold"][1]:
            return _hold(self.end)
        t_land = t - ph["land"][0]
        if t_land < half_down:
            return _min_jerk(self.end, above_spot, t_land, half_down)
        return _min_jerk(
            above_spot, self.landing_spot, min(t_land - half_down, half_down), half_down
        )

    def _traverse_at(self, tau: float) -> np.ndarray:
        length = float(np.linalg.norm(self.traverse))
        if length == 0.0:
            return _hold(self.start)
        direction = self.traverse / length
        speed = length / (self.traverse_s - self.ramp_s)
        s, v = _ramped_distance(tau, self.traverse_s, self.ramp_s, speed)
        return np.r_[self.start + s * direction, v * direction]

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
        cruise = np.linalg.norm(self.traverse) / (self.traverse_s - self.ramp_s)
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


def _hold(p: np.ndarray) -> np.ndarray:
    return np.r_[p, 0.0, 0.0, 0.0]


def _min_jerk(p0: np.ndarray, p1: np.ndarray, t: float, duration: float) -> np.ndarray:
    s = min(max(t / duration, 0.0), 1.0)
    shape = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    rate = (30.0 * s * s - 60.0 * s**3 + 30.0 * s**4) / duration
    return np.r_[p0 + (p1 - p0) * shape, (p1 - p0) * rate]


def _ramped_distance(tau: float, total: float, ramp: float, speed: float) -> tuple[float, float]:
    """Distance and speed at tau of a cruise at ``speed`` with smoothstep ramps of ``ramp``."""
    tau = min(max(tau, 0.0), total)

    def up(t: float) -> tuple[float, float]:
        u = t / ramp
        return speed * ramp * (u**3 - 0.5 * u**4), speed * u * u * (3.0 - 2.0 * u)

    if tau < ramp:
        return up(tau)
    if tau <= total - ramp:
        return speed * (tau - 0.5 * ramp), speed
    s_back, v_back = up(total - tau)
    return speed * (total - ramp) - s_back, v_back


def team_references(config, ramp_s: float = 0.5) -> dict[str, VehicleReference]:
    """One reference per vehicle of a FlightConfig (groundstation.config)."""
    traj = config.trajectory
    duration = float(np.linalg.norm(np.asarray(traj.traverse_m))) / traj.speed_m_s + ramp_s
    return {
        name: VehicleReference(
            vehicle=name,
            pad=np.asarray(config.vehicles[name].pad_m, dtype=float),
            start=np.asarray(config.start_position(name), dtype=float),
            traverse=np.asarray(config.traverse_of(name), dtype=float),
            takeoff_s=traj.takeoff_s,
            settle_s=traj.settle_s,
            traverse_s=duration,
            hold_s=traj.hold_end_s,
            land_s=traj.land_s,
            ramp_s=ramp_s,
        )
        for name in config.vehicle_names
    }
