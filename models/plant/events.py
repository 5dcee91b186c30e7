"""What the plant reports instead of silently producing bad states."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

EventKind = Literal[
    "nan_command",  # a setpoint with a non-finite value: rejected, previous setpoint kept
    "bad_command",  # a setpoint out of range (rates, thrust counts): rejected likewise
    "bad_interaction",  # a user interaction model returned non-finite or misshaped values
    "below_floor",  # the floor stopped a body that would have gone through it (hard impact)
    "touchdown",  # the floor stopped a body slower than events.hard_landing_m_s (a landing)
    "collision",  # two bodies' centres closer than events.collision_distance_m
    "tumble",  # firmware tumble check: motors cut for good
    "watchdog_level",  # no setpoint for watchdog_level_s: levelling
    "watchdog_off",  # no setpoint for watchdog_off_s: motors off, thrust locked
    "watchdog_cleared",  # a setpoint arrived while levelling: back to rate mode
]


@dataclass(frozen=True)
class PlantEvent:
    """One event: simulated time [s], vehicle name ("" for none), kind, human-readable detail."""

    t_s: float
    vehicle: str
    kind: EventKind
    detail: str
