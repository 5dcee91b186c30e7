"""The hover-thrust watch: a thrust calibration that does not match the firmware, in flight.

The thrust constant is a compile-time choice of the firmware (docs/hardware.md): with a
wrong calibration on the ground, the vehicle gets ``r`` times the thrust the controller
commands, and a controller that adapts (L1) or integrates settles on about ``1 / r`` times
the thrust that should hold the vehicle (1.5 x for a ground calibrated for 0.18 N per motor
flying a 0.12 N build), with that much less headroom left; one that does not, sags.

What should hold the vehicle is its weight minus the interaction force its controller models
(``m g - m a_model_z``, a_model from ControlDiagnostics): the watch low-passes (time constant
``time_constant_s``) the ratio of the commanded thrust (LinkStats.thrust_n, the last
setpoint the link sent) to that, while the vehicle flies (commanded at least half its
weight). A ratio outside ``1 +- band`` warns at once and, held for ``persist_s``, trips
``actions.hover_thrust`` (default land) for that vehicle alone. A sample is skipped while
another vehicle is above it within ``downwash_radius_m`` and the controller models no
interaction (a_model_z = 0: its downwash would read as a calibration error).

Measured in the in-process simulator on the tight I-stack (l1_knode_dw_mpc, 1 s means of
the ratio while flying): 0.88-1.19 with the right calibration on all three vehicles,
1.38-1.94 with the plant built for 0.12 N per motor and the ground calibrated for 0.18 N.
Pure: (memory, message) -> memory and (settings, team, memory, t_s) -> findings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from groundstation.safety.actions import Finding

FLYING_FRACTION = 0.5
"""A command below this fraction of the weight is no hover (on the floor, cut, landing)."""


@dataclass(frozen=True)
class HoverWatch:
    """One vehicle's low-passed thrust ratio, its last sample [s] and since when it is far
    from 1 [s] (NaN: not far)."""

    ratio: float = math.nan
    t_s: float = math.nan
    far_since_s: float = math.nan


def watch(old: HoverWatch, thrust_n: float, expected_n: float, t_s: float, limits) -> HoverWatch:
    """``old`` after one sample: commanded ``thrust_n`` against ``expected_n`` [N] at ``t_s``."""
    if not (math.isfinite(thrust_n) and expected_n > 0.0) or thrust_n < (
        FLYING_FRACTION * expected_n
    ):
        return HoverWatch()
    sample = thrust_n / expected_n
    if math.isnan(old.ratio) or not t_s > old.t_s:
        ratio = sample if math.isnan(old.ratio) else old.ratio
    else:
        k = 1.0 - math.exp(-(t_s - old.t_s) / limits.time_constant_s)
        ratio = old.ratio + k * (sample - old.ratio)
    far = abs(ratio - 1.0) > limits.band
    since = (old.far_since_s if math.isfinite(old.far_since_s) else t_s) if far else math.nan
    return HoverWatch(ratio, t_s, since)


def remember_model(memory, vehicle: str, a_model_z_m_s2: float):
    """The vertical interaction acceleration the vehicle's controller models now [m/s^2]."""
    return replace(memory, a_model_z={**memory.a_model_z, vehicle: float(a_model_z_m_s2)})


def remember_thrust(memory, msg, now_s: float, settings, mass_kg: float, gravity_m_s2: float):
    """``memory`` after a LinkStats ``msg`` (its ``thrust_n``) of a vehicle of ``mass_kg``."""
    v = msg.vehicle
    a_model = memory.a_model_z.get(v, 0.0)
    old = memory.hover.get(v, HoverWatch())
    if a_model == 0.0 and _under_another(memory, v, settings.downwash_radius_m):
        return memory  # an unmodelled downwash: no evidence either way
    new = watch(old, msg.thrust_n, mass_kg * (gravity_m_s2 - a_model), now_s,
                settings.hover_thrust)  # fmt: skip
    return replace(memory, hover={**memory.hover, v: new})


def _under_another(memory, vehicle: str, radius_m: float) -> bool:
    own = memory.states.get(vehicle)
    if own is None:
        return False
    x, y, z = own.position_m
    return any(
        s.position_m[2] > z and math.hypot(s.position_m[0] - x, s.position_m[1] - y) < radius_m
        for name, s in memory.states.items()
        if name != vehicle
    )


def hover_thrust(settings, team, memory, t_s) -> list[Finding]:
    """A ratio outside ``1 +- band``: warn; for ``persist_s``: ``actions.hover_thrust``."""
    limits, out = settings.hover_thrust, []
    for v in team.vehicles:
        w = memory.hover.get(v)
        if w is None or math.isnan(w.far_since_s):
            continue
        held = w.t_s - w.far_since_s
        what = (
            f"{v}: hover thrust {w.ratio:.2f} x what should hold it for {held:.1f} s "
            f"(is vehicles.{v}.thrust right for its firmware build?)"
        )
        if held >= limits.persist_s:
            out.append(Finding("hover_thrust", settings.actions.hover_thrust, what, (v,)))
        else:
            out.append(Finding("hover_thrust_warn", "warn", what, (v,)))
    return out
