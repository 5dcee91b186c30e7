"""Rules on the vehicles' poses: separation, geofence (with look-ahead and escalation), tumble.

Each rule is a pure function (settings, vehicles, memory, t_s) -> [Finding]; times are seconds
on the flight clock, positions world frame [m]. The newest valid state of a vehicle is judged
even when it is stale (staleness is its own rule).
"""

from __future__ import annotations

import itertools
import math

from groundstation.safety.actions import Finding
from groundstation.safety.memory import UPSIDE_DOWN_DEG, UPSIDE_DOWN_S, outside_axes, tilt_deg


def inside_ellipsoid(a, b, xy_m: float, z_m: float) -> bool:
    """True when point ``b`` is inside the ellipsoid of radii (xy_m, xy_m, z_m) around ``a``."""
    dx, dy, dz = (p - q for p, q in zip(a, b, strict=True))
    return (dx * dx + dy * dy) / (xy_m * xy_m) + dz * dz / (z_m * z_m) < 1.0


def separation(settings, vehicles, memory, t_s) -> list[Finding]:
    """Two vehicles inside each other's ellipsoid: the action reaches both."""
    sep, action = settings.separation, settings.actions.separation
    known = [(v, memory.states[v]) for v in vehicles if v in memory.states]
    out = []
    for (a, sa), (b, sb) in itertools.combinations(known, 2):
        if inside_ellipsoid(sa.position_m, sb.position_m, sep.xy_m, sep.z_m):
            gap = math.dist(sa.position_m, sb.position_m)
            reason = f"{a} and {b} inside the separation ellipsoid ({gap:.3f} m)"
            out.append(Finding("separation", action, reason, (a, b)))
    return out


def geofence(settings, vehicles, memory, t_s) -> list[Finding]:
    """Outside the box, or about to leave it (position + velocity x look-ahead on x, y and
    the ceiling; the floor stops a descending vehicle), trips ``actions.geofence``; still
    outside ``geofence_grace_s`` after leaving and moving further out: cut (alone)."""
    lo, hi = settings.geofence.min_m, settings.geofence.max_m
    out = []
    for v in vehicles:
        state = memory.states.get(v)
        if state is None:
            continue
        p, vel = state.position_m, state.velocity_m_s
        where = ", ".join(f"{x:.2f}" for x in p)
        axes = outside_axes(p, lo, hi)
        if axes:
            since = memory.timers[v].outside_since_s
            away = any((vel[i] > 0.0) if p[i] > hi[i] else (vel[i] < 0.0) for i in axes)
            if state.t_s - since >= settings.geofence_grace_s and away:
                out.append(
                    Finding(
                        "geofence_escalation",
                        "cut",
                        f"{v}: still leaving the geofence at [{where}] "
                        f"{state.t_s - since:.1f} s after it left",
                        (v,),
                    )
                )
            else:
                out.append(
                    Finding(
                        "geofence",
                        settings.actions.geofence,
                        f"{v}: outside the geofence at [{where}]",
                        (v,),
                    )
                )
            continue
        ahead = [x + u * settings.geofence_lookahead_s for x, u in zip(p, vel, strict=True)]
        soon = [i for i in outside_axes(ahead, lo, hi) if i < 2 or ahead[i] > hi[i]]
        if soon:
            reason = (
                f"{v}: leaves the geofence within {settings.geofence_lookahead_s:g} s "
                f"(at [{where}], moving {math.hypot(*vel):.2f} m/s)"
            )
            out.append(Finding("geofence", settings.actions.geofence, reason, (v,)))
    return out


def tumble(settings, vehicles, memory, t_s) -> list[Finding]:
    """Tilted beyond ``tilt_max_deg`` for ``tumble_s``, or upside down for 0.1 s: cut alone
    (the firmware's tumble check, crazyflie-firmware src/modules/src/supervisor.c with the
    limits of platform_defaults.h). A shorter tilt warns. Poses refused by the mocap gate
    since a refused flip (turning faster than the gyro's 2000 deg/s, which no attitude
    controller does) for 0.1 s are tumbling too: such a tumble is never an accepted tilt."""
    out = []
    for v in vehicles:
        state = memory.states.get(v)
        if state is None:
            continue
        timers = memory.timers[v]
        flipping_s = timers.refused_s - timers.flipping_since_s
        if flipping_s >= UPSIDE_DOWN_S:
            reason = f"{v}: tumbling, poses refused as flips for {flipping_s:.2f} s"
            out.append(Finding("tumble", "cut", reason, (v,)))
            continue
        tilt = tilt_deg(state.quaternion_xyzw)
        tilted_s = state.t_s - timers.tilted_since_s
        upside_s = state.t_s - timers.upside_down_since_s
        if tilted_s >= settings.tumble_s or upside_s >= UPSIDE_DOWN_S:
            kind = "upside down" if upside_s >= UPSIDE_DOWN_S else "tumbling"
            out.append(
                Finding(
                    "tumble",
                    "cut",
                    f"{v}: {kind}, tilted {tilt:.0f} deg for {tilted_s:.2f} s",
                    (v,),
                )
            )
        elif not math.isnan(tilted_s):
            limit = UPSIDE_DOWN_DEG if tilt > UPSIDE_DOWN_DEG else settings.tilt_max_deg
            out.append(
                Finding(
                    "tilt",
                    "warn",
                    f"{v}: tilted {tilt:.0f} deg (> {limit:g}) for {tilted_s:.2f} s",
                    (v,),
                )
            )
    return out
