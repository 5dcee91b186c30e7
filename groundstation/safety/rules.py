"""The supervisor's minimum rule set, pure: what it remembers, and the verdict it draws.

Rules (thresholds from the config's ``[supervisor]`` table, chosen per formation):

- mocap staleness: a vehicle without a valid state for ``mocap_stale_s`` (or never seen)
  -> ``land``;
- heartbeats: a critical process silent for ``heartbeat_timeout_s`` (or never heard), or one
  that reports ``failed`` -> ``land``; a non-critical one (the viewer) -> ``warn``;
- separation: two vehicles inside each other's ellipsoid (horizontal radius ``xy_m``,
  vertical ``z_m``, axis-aligned in the world frame) -> ``land``;
- geofence: a vehicle outside the box -> ``land``;
- tilt: a vehicle tilted more than ``tilt_max_deg`` from upright -> ``stop``.

The verdict is the most severe level over all rules (ok < warn < land < stop) with every
reason. Times are seconds on the flight clock; state times are the mocap time stamps, process
times when the supervisor heard them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from groundstation.config import SupervisorSettings
from groundstation.messages import Heartbeat, VehicleState

LEVELS = ("ok", "warn", "land", "stop")


def worst(a: str, b: str) -> str:
    """The more severe of two verdict levels."""
    return a if LEVELS.index(a) >= LEVELS.index(b) else b


@dataclass(frozen=True)
class Memory:
    """What the supervisor knows: latest valid state per vehicle, when each process spoke."""

    states: Mapping[str, VehicleState] = field(default_factory=dict)
    heard_s: Mapping[str, float] = field(default_factory=dict)
    process_state: Mapping[str, str] = field(default_factory=dict)


def remember_state(memory: Memory, msg: VehicleState) -> Memory:
    """Keep ``msg`` if it is valid and newer than what is known of its vehicle."""
    known = memory.states.get(msg.vehicle)
    if not msg.valid or (known is not None and known.t_s >= msg.t_s):
        return memory
    return replace(memory, states={**memory.states, msg.vehicle: msg})


def remember_heartbeat(memory: Memory, msg: Heartbeat, heard_at_s: float) -> Memory:
    return replace(
        memory,
        heard_s={**memory.heard_s, msg.process: heard_at_s},
        process_state={**memory.process_state, msg.process: msg.state},
    )


@dataclass(frozen=True)
class Judgement:
    level: str
    reasons: tuple[str, ...]


def judge(
    settings: SupervisorSettings,
    vehicles: tuple[str, ...],
    processes: Mapping[str, bool],
    memory: Memory,
    t_s: float,
) -> Judgement:
    """The verdict at ``t_s`` for ``vehicles`` and ``processes`` (name -> critical)."""
    found: list[tuple[str, str]] = []
    found += _staleness(settings, vehicles, memory, t_s)
    found += _heartbeats(settings, processes, memory, t_s)
    found += _separation(settings, vehicles, memory)
    found += _geofence_and_tilt(settings, vehicles, memory)
    level = "ok"
    for lvl, _ in found:
        level = worst(level, lvl)
    return Judgement(level, tuple(reason for _, reason in found))


def _staleness(settings, vehicles, memory, t_s):
    out = []
    for v in vehicles:
        state = memory.states.get(v)
        if state is None:
            out.append(("land", f"{v}: never seen by mocap"))
        elif t_s - state.t_s > settings.mocap_stale_s:
            out.append(("land", f"{v}: no valid mocap for {t_s - state.t_s:.3f} s"))
    return out


def _heartbeats(settings, processes, memory, t_s):
    out = []
    for name, critical in processes.items():
        level = "land" if critical else "warn"
        heard = memory.heard_s.get(name)
        if heard is None:
            out.append((level, f"{name}: never heard"))
        elif t_s - heard > settings.heartbeat_timeout_s:
            out.append((level, f"{name}: silent for {t_s - heard:.2f} s"))
        elif memory.process_state.get(name) == "failed":
            out.append((level, f"{name}: failed"))
    return out


def inside_ellipsoid(a, b, xy_m: float, z_m: float) -> bool:
    """True when point ``b`` is inside the ellipsoid of radii (xy_m, xy_m, z_m) around ``a``."""
    dx, dy, dz = (p - q for p, q in zip(a, b, strict=True))
    return (dx * dx + dy * dy) / (xy_m * xy_m) + dz * dz / (z_m * z_m) < 1.0


def _separation(settings, vehicles, memory):
    sep, out = settings.separation, []
    known = [(v, memory.states[v]) for v in vehicles if v in memory.states]
    for (a, sa), (b, sb) in itertools.combinations(known, 2):
        if inside_ellipsoid(sa.position_m, sb.position_m, sep.xy_m, sep.z_m):
            gap = math.dist(sa.position_m, sb.position_m)
            out.append(("land", f"{a} and {b} inside the separation ellipsoid ({gap:.3f} m)"))
    return out


def tilt_deg(q_xyzw) -> float:
    """Angle between body z and world z [deg] for a quaternion [qx, qy, qz, qw]."""
    qx, qy, _, _ = q_xyzw
    cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))


def _geofence_and_tilt(settings, vehicles, memory):
    lo, hi = settings.geofence.min_m, settings.geofence.max_m
    out = []
    for v in vehicles:
        state = memory.states.get(v)
        if state is None:
            continue
        p = state.position_m
        if not all(a <= x <= b for a, x, b in zip(lo, p, hi, strict=True)):
            where = ", ".join(f"{x:.2f}" for x in p)
            out.append(("land", f"{v}: outside the geofence at [{where}]"))
        tilt = tilt_deg(state.quaternion_xyzw)
        if tilt > settings.tilt_max_deg:
            out.append(("stop", f"{v}: tilted {tilt:.0f} deg"))
    return out
