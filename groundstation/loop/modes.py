"""What a vehicle's loop does this tick, from the flight phase and the supervisor's action.

Modes: ``idle`` (send nothing), ``zero`` (zero-thrust setpoints: arm, disarm), ``track``
(follow the team reference), ``hold`` (hold the position where the hold began), ``descend``
(leave the stack sideways, then descend: :mod:`groundstation.loop.descent`; fast sideways
on the supervisor's ``evade``), ``cut`` (zero thrust now, latched until the flight ends).
"""

from __future__ import annotations

import numpy as np

MODES = ("idle", "zero", "track", "hold", "descend", "cut")
AIRBORNE = ("takeoff", "formation_hold", "trajectory", "land", "abort")
ACTIONS = ("ok", "warn", "hold", "land", "evade", "cut")
"""Per-vehicle supervisor actions (``Verdict.action_for``)."""


def control_mode(phase: str | None, phase_fresh: bool, action: str | None, failsafe: str) -> str:
    """The loop's mode.

    ``phase``: the launcher's latest phase (None: never heard), ``phase_fresh``: heard
    recently; ``action``: the supervisor's action for this vehicle from the latest fresh
    verdict (None: no fresh verdict); ``failsafe``: "land" or "cut", what to do in the air
    when the verdict or the launcher falls silent.
    """
    if action == "cut":
        return "cut"
    if phase is None or phase == "connect":
        return "idle"
    if phase not in AIRBORNE:
        return "zero"
    if not phase_fresh or action is None:
        return "descend" if failsafe == "land" else "cut"
    if action in ("land", "evade") or phase == "abort":
        return "descend"
    if action == "hold":
        return "hold"
    return "track"


def on_floor(position_m, velocity_m_s, floor_z_m: float, height_m: float = 0.05) -> bool:
    """True when a vehicle is within ``height_m`` of the floor and nearly at rest."""
    return bool(
        position_m[2] <= floor_z_m + height_m and float(np.linalg.norm(velocity_m_s)) < 0.25
    )
