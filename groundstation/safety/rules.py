"""The supervisor's rules, pure: what it remembers (memory.py) and the verdict it draws.

:func:`judge` runs every rule on the memory at ``t_s`` (the supervisor's flight clock, s) and
resolves the findings into one action per vehicle (actions.py): each rule's action comes from
``[supervisor.actions]``; a tumbling vehicle, one that keeps leaving the geofence, and one
already cut are cut alone, and the vehicles in the downwash column below a cut vehicle land;
a vehicle whose radio link is dead is lost: cut, and its column above and below lands.
The rules (docs/safety.md says what each does, its default action, and why):

- vehicles (rules_vehicle.py): separation ellipsoid, geofence with look-ahead and escalation,
  tumble;
- motion capture (rules_mocap.py): staleness, stamps from the future, frame rate, occlusion,
  rejected outliers;
- team (rules_team.py): heartbeats, radio links (degraded: a warning; dead: the vehicle is
  lost), batteries (load-compensated), controllers, the command latency against the
  controllers' margin;
  the hover thrust against what should hold the vehicle (hover_watch.py: a calibration that
  does not match the firmware).

The shell feeds messages through the ``remember_*`` functions, calls :func:`judge`, publishes
the Verdict and latches the cuts with :func:`remember_cuts`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from groundstation.config import SupervisorSettings
from groundstation.safety import hover_watch, rules_mocap, rules_team, rules_vehicle
from groundstation.safety.actions import LEVELS, Finding, resolve, worst_level
from groundstation.safety.memory import (
    Memory,
    remember_controller,
    remember_cuts,
    remember_health,
    remember_heartbeat,
    remember_link,
    remember_state,
    remember_to_radio,
    tilt_deg,
)
from groundstation.safety.rules_vehicle import inside_ellipsoid

__all__ = [
    "LEVELS",
    "Judgement",
    "Memory",
    "Team",
    "inside_ellipsoid",
    "judge",
    "remember_controller",
    "remember_cuts",
    "remember_health",
    "remember_heartbeat",
    "remember_link",
    "remember_state",
    "remember_to_radio",
    "tilt_deg",
    "worst",
]

worst = worst_level


@dataclass(frozen=True)
class Team:
    """What the rules judge: the vehicles (config order), the supervised processes (name ->
    critical), each vehicle's command rate [Hz] (for the late-tick fraction)."""

    vehicles: tuple[str, ...]
    processes: Mapping[str, bool] = field(default_factory=dict)
    command_rate_hz: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Judgement:
    """The verdict's content: the team ``level``, every reason, per-vehicle actions (aligned
    with ``vehicles``), the findings' keys (for change events) and the vehicles cut now that
    were not before (to latch: only vehicles mocap has seen, so that a rule tripping before
    the flight, "never seen", cannot latch a cut nobody can undo)."""

    level: str
    reasons: tuple[str, ...]
    vehicles: tuple[str, ...] = ()
    actions: tuple[str, ...] = ()
    keys: frozenset = frozenset()
    cut: Mapping[str, str] = field(default_factory=dict)

    def action_for(self, vehicle: str) -> str:
        return dict(zip(self.vehicles, self.actions, strict=True)).get(vehicle, "ok")


VEHICLE_RULES = (rules_vehicle.separation, rules_vehicle.geofence, rules_vehicle.tumble)
MOCAP_RULES = (rules_mocap.staleness, rules_mocap.future_stamps, rules_mocap.health)
TEAM_RULES = (rules_team.heartbeats, rules_team.links, rules_team.dead_links,
              rules_team.batteries, rules_team.controllers, rules_team.command_latency,
              hover_watch.hover_thrust)  # fmt: skip


def findings(settings: SupervisorSettings, team: Team, memory: Memory, t_s: float) -> list:
    """Every rule's findings at ``t_s``, latched cuts first."""
    found = [
        Finding("cut_latched", "cut", f"{v}: cut earlier ({why})", (v,))
        for v, why in memory.cut.items()
        if v in team.vehicles
    ]
    for rule in VEHICLE_RULES + MOCAP_RULES:
        found += rule(settings, team.vehicles, memory, t_s)
    for rule in TEAM_RULES:
        found += rule(settings, team, memory, t_s)
    return found


def judge(settings: SupervisorSettings, team: Team, memory: Memory, t_s: float) -> Judgement:
    """The verdict at ``t_s`` for ``team``."""
    positions = {v: s.position_m for v, s in memory.states.items()}
    res = resolve(
        findings(settings, team, memory, t_s), team.vehicles, positions, settings.downwash_radius_m
    )
    cut = {
        v: _cut_reason(v, res.findings)
        for v, a in res.actions.items()
        if a == "cut" and v not in memory.cut and v in memory.states
    }
    return Judgement(
        level=res.level,
        reasons=tuple(f.reason for f in res.findings),
        vehicles=team.vehicles,
        actions=tuple(res.actions[v] for v in team.vehicles),
        keys=frozenset(f.key for f in res.findings),
        cut=cut,
    )


def _cut_reason(vehicle: str, found) -> str:
    for f in found:
        if f.base == "cut" and (vehicle in f.vehicles or not f.vehicles or f.action == "cut_all"):
            return f.reason
    return "cut"
