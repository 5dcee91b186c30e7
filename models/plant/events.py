"""What the plant reports instead of silently producing bad states."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from models.plant.layout import MODE_LEVEL, MODE_LOCKED, MODE_OFF, MODE_RATE, Z
from models.plant.settings import PlantSettings

EventKind = Literal[
    "nan_command",  # a setpoint with a non-finite value: rejected, previous setpoint kept
    "bad_command",  # a setpoint out of range (rates, thrust counts): rejected likewise
    "bad_interaction",  # a user interaction model returned non-finite or misshaped values
    "below_floor",  # the floor stopped a body that would have gone through it (hard impact)
    "touchdown",  # the floor stopped a body slower than events.hard_landing_m_s (a landing)
    "collision",  # two bodies' centres closer than events.collision_distance_m
    "tumble",  # firmware tumble check: motors cut for good
    "thrust_locked",  # a setpoint with thrust arrived while thrust is locked: ignored
    "watchdog_level",  # no setpoint for watchdog_level_s: levelling
    "watchdog_off",  # no setpoint for watchdog_off_s: motors off, thrust locked
    "watchdog_cleared",  # a setpoint arrived while levelling: back to rate mode
    "emergency_stop",  # emergency stop (request or its watchdog): locked, reboot required
    "es_watchdog_armed",  # the first emergency-stop watchdog notification arrived
    "param_set",  # a firmware parameter the plant models was written (flight mode)
    "not_modelled",  # a command the plant receives but does not model (high-level take-off, ...)
    "high_level_land",  # the onboard high-level commander planned a landing
    "high_level_stop",  # its landing is over (or it was stopped): motors off
    "high_level_refused",  # a high-level command it refused (no position estimate, ...)
]


@dataclass(frozen=True)
class PlantEvent:
    """One event: simulated time [s], vehicle name ("" for none), kind, human-readable detail."""

    t_s: float
    vehicle: str
    kind: EventKind
    detail: str


def collision_events(
    positions: np.ndarray, previous: frozenset, names: Sequence[str], limit_m: float, t_s: float
) -> tuple[frozenset[tuple[int, int]], list[PlantEvent]]:
    """Pairs (i < j) closer than limit_m, and a collision event for each new one."""
    dist = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    pairs = frozenset((i, j) for i, j in zip(*np.nonzero(dist < limit_m), strict=True) if i < j)
    events = []
    for i, j in sorted(pairs - previous):
        detail = f"{names[i]} and {names[j]} {dist[i, j]:.3f} m apart"
        events.append(PlantEvent(t_s, names[i], "collision", detail))
    return pairs, events


def state_change_events(
    old: np.ndarray, new: np.ndarray, names: Sequence[str], settings: PlantSettings, t_s: float
) -> list[PlantEvent]:
    """Floor contacts, tumbles and watchdog transitions between two (N, Z.width) states."""
    mode, contact, crashed = Z.index("mode"), Z.index("contact"), Z.index("crashed")
    age, estop = Z.index("age"), Z.index("estop")
    events = []
    for i in np.nonzero(new[:, Z.index("event")])[0]:
        name = names[i]
        if new[i, contact] > old[i, contact]:
            speed = new[i, Z.index("impact")]
            kind = "below_floor" if speed >= settings.events.hard_landing_m_s else "touchdown"
            events.append(PlantEvent(t_s, name, kind, f"stopped by the floor at {speed:.3f} m/s"))
        if new[i, crashed] > old[i, crashed]:
            events.append(PlantEvent(t_s, name, "tumble", "tumble check: motors cut"))
        if new[i, estop] > old[i, estop]:
            detail = "emergency-stop watchdog expired: locked, reboot required"
            events.append(PlantEvent(t_s, name, "emergency_stop", detail))
        before, after = old[i, mode], new[i, mode]
        if after != before and new[i, crashed] == 0 and after != MODE_LOCKED:
            kind = _mode_event(before, after, new[i, age], settings)
            if kind:
                detail = f"last setpoint {new[i, age]:.3f} s ago"
                events.append(PlantEvent(t_s, name, kind, detail))
    return events


def _mode_event(before: float, after: float, age: float, settings: PlantSettings) -> str:
    if after == MODE_LEVEL:
        return "watchdog_level"
    if after == MODE_OFF and age > settings.firmware.watchdog_off_s:
        return "watchdog_off"
    if before == MODE_LEVEL and after == MODE_RATE:
        return "watchdog_cleared"
    return ""
