"""Landing references used when a flight is cut short: leave the stack sideways, then descend.

A vehicle in a stack that descends vertically lands on the vehicles below it. An abort
therefore first moves each vehicle horizontally by its ``leave_xy`` offset (the reverse of the
take-off's sideways join: pad minus slot, so the team spreads to its pads' pattern wherever
it is), at its current height, then holds there until its column is clear (``descend_from_s``
is set by the vehicle loop once no vehicle is below it), and only then descends to the floor.
An **evading** vehicle (the supervisor's ``evade``: a cut or lost vehicle is in its column)
makes the sideways move at ``EVADE_SPEED_M_S`` instead: a vehicle lost under it climbs into
it within about 0.8 s of the link's death (docs/safety.md, the fault matrix).
Same interface as ``VehicleReference.sample``: (n, 6) [p m, v m/s], world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MJ_SPEED = 1.875  # peak speed of a minimum-jerk move of length L over T is MJ_SPEED L / T
EVADE_SPEED_M_S = 1.0
"""Peak speed of an evading vehicle's sideways move [m/s]: 0.5 m in 0.94 s, at most
5.77 L / T^2 = 3.3 m/s^2 (a tilt of 19 deg)."""


def _min_jerk(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shape and its derivative (per unit of normalised time) of a minimum-jerk move."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s - 60.0 * s**3 + 30.0 * s**4


@dataclass(frozen=True)
class LandingReference:
    """From ``start`` at ``t0_s``: a horizontal move by ``leave_xy`` [m], then a descent to
    ``floor_z_m``; each minimum-jerk with a peak speed of ``speed_m_s`` (the sideways move
    at ``leave_speed_m_s`` when it is finite: an evasion)."""

    start: np.ndarray
    leave_xy: np.ndarray
    floor_z_m: float
    t0_s: float
    speed_m_s: float = 0.3
    descend_from_s: float = math.inf  # when the descent starts [s]; inf: hold after leaving
    leave_speed_m_s: float = math.nan  # peak speed of the sideways move [m/s]; NaN: speed_m_s

    @property
    def evading(self) -> bool:
        return math.isfinite(self.leave_speed_m_s)

    @property
    def leave_s(self) -> float:
        dist = float(np.linalg.norm(self.leave_xy))
        speed = self.leave_speed_m_s if self.evading else self.speed_m_s
        return MJ_SPEED * dist / speed if dist > 1e-3 else 0.0

    def evade(self, position: np.ndarray, t_s: float) -> LandingReference:
        """This landing from ``position`` at ``t_s`` with the rest of its sideways move made
        fast (itself when it already evades or has left the stack)."""
        if self.evading or t_s >= self.left_at_s:
            return self
        target = np.asarray(self.start[:2]) + self.leave_xy
        return LandingReference(np.asarray(position[:3], dtype=float).copy(),
                                target - np.asarray(position[:2]), self.floor_z_m, t_s,
                                self.speed_m_s, leave_speed_m_s=EVADE_SPEED_M_S)  # fmt: skip

    @property
    def descend_s(self) -> float:
        drop = max(float(self.start[2]) - self.floor_z_m, 0.0)
        return max(MJ_SPEED * drop / self.speed_m_s, 0.5)

    @property
    def left_at_s(self) -> float:
        """When the sideways move ends [s, flight clock]."""
        return self.t0_s + self.leave_s

    @property
    def descending_from_s(self) -> float:
        """When the vertical part starts [s, flight clock]: not before the stack is left."""
        return max(self.left_at_s, self.descend_from_s)

    @property
    def end_s(self) -> float:
        """When the vehicle is on the floor [s] (inf while its column is not clear)."""
        return self.descending_from_s + self.descend_s

    def sample(self, times: np.ndarray) -> np.ndarray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        out = np.zeros((times.size, 6))
        out[:, :3] = self.start[:3]
        if self.leave_s > 0.0:
            shape, rate = _min_jerk((times - self.t0_s) / self.leave_s)
            out[:, :2] += shape[:, None] * self.leave_xy
            out[:, 3:5] = (rate / self.leave_s)[:, None] * self.leave_xy
        if not math.isfinite(self.descending_from_s):
            return out
        shape, rate = _min_jerk((times - self.descending_from_s) / self.descend_s)
        drop = self.floor_z_m - float(self.start[2])
        out[:, 2] += drop * shape
        out[:, 5] = drop * rate / self.descend_s
        return out
