"""From findings to one action per vehicle (pure).

A rule that trips yields a :class:`Finding`: its configured action (``warn``, ``hold``,
``hold_all``, ``land``, ``land_all``, ``cut``, ``cut_all``: ``[supervisor.actions]``), the
vehicles it concerns (none: the whole team) and a reason. :func:`resolve` gives each vehicle
the most severe action that reaches it (ok < warn < hold < land < cut): a plain action reaches
the finding's vehicles, an ``_all`` action or a team finding every vehicle. Then the
**downwash column**: a vehicle below a cut one, closer horizontally than
``downwash_radius_m``, lands at once (a falling vehicle and the loss of its downwash both hit
the vehicles under it; their landing first moves sideways out of the column). A **lost**
vehicle (a finding of rule LOST: its radio link is dead, so the ground cannot command it) is
cut too, and the vehicles **above** it in its column evade as well: the firmware holds a lost
vehicle's last thrust until its watchdogs stop it, so one under others climbs into them, one
over others falls onto them. The team
level is the worst level the actions imply (cut -> stop, land -> land, hold and warn -> warn).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from groundstation.messages import ACTION_LEVEL

ORDER = ("ok", "warn", "hold", "land", "evade", "cut")
LEVELS = ("ok", "warn", "land", "stop")
LOST = "link_dead"
"""The rule (rules_team.dead_links) whose vehicle is lost: its column above and below lands."""


def worse(a: str, b: str) -> str:
    """The more severe of two vehicle actions."""
    return a if ORDER.index(a) >= ORDER.index(b) else b


def worst_level(a: str, b: str) -> str:
    """The more severe of two team levels (ok < warn < land < stop)."""
    return a if LEVELS.index(a) >= LEVELS.index(b) else b


@dataclass(frozen=True)
class Finding:
    """A rule that tripped: ``rule`` (its key in [supervisor.actions], or a fixed name),
    ``action`` (a config action), ``vehicles`` concerned (empty: the team), ``reason``."""

    rule: str
    action: str
    reason: str
    vehicles: tuple[str, ...] = ()

    @property
    def base(self) -> str:
        """The vehicle action without its scope: land_all -> land."""
        return self.action.removesuffix("_all")

    @property
    def key(self) -> tuple[str, tuple[str, ...]]:
        """What identifies the finding across verdicts (its text may change every time)."""
        return self.rule, self.vehicles


@dataclass(frozen=True)
class Resolution:
    """Each vehicle's action, the team level and every reason (column rule included)."""

    actions: dict[str, str]
    level: str
    findings: tuple[Finding, ...]


def targets(finding: Finding, vehicles: Sequence[str]) -> tuple[str, ...]:
    """The vehicles a finding's action reaches."""
    if finding.action.endswith("_all") or not finding.vehicles:
        return tuple(vehicles)
    return tuple(v for v in finding.vehicles if v in vehicles)


def resolve(
    findings: Iterable[Finding],
    vehicles: Sequence[str],
    positions: Mapping[str, Sequence[float]],
    downwash_radius_m: float,
) -> Resolution:
    """Per-vehicle actions from ``findings``; ``positions`` are the last known (world, m)."""
    found = list(findings)
    actions = dict.fromkeys(vehicles, "ok")
    level = "ok"
    for f in found:
        level = worst_level(level, ACTION_LEVEL[f.base])
        for v in targets(f, vehicles):
            actions[v] = worse(actions[v], f.base)
    lost = {v for f in found if f.rule == LOST for v in targets(f, vehicles)}
    for cut in [v for v in vehicles if actions[v] == "cut" and v in positions]:
        column = [(v, "below") for v in below(cut, vehicles, positions, downwash_radius_m)]
        if cut in lost:
            column += [(v, "above") for v in above(cut, vehicles, positions, downwash_radius_m)]
        for v, where in column:
            if ORDER.index(actions[v]) < ORDER.index("evade"):
                actions[v] = "evade"
                level = worst_level(level, "land")
                what = f"lost {cut} (its column)" if cut in lost else f"cut {cut} (downwash column)"
                found.append(Finding("downwash_column", "evade", f"{v}: {where} {what}", (v,)))
    return Resolution(actions, level, tuple(found))


def below(
    vehicle: str,
    vehicles: Sequence[str],
    positions: Mapping[str, Sequence[float]],
    radius_m: float,
) -> list[str]:
    """The vehicles lower than ``vehicle`` within ``radius_m`` of its vertical axis."""
    return _column(vehicle, vehicles, positions, radius_m, lower=True)


def above(
    vehicle: str,
    vehicles: Sequence[str],
    positions: Mapping[str, Sequence[float]],
    radius_m: float,
) -> list[str]:
    """The vehicles higher than ``vehicle`` within ``radius_m`` of its vertical axis."""
    return _column(vehicle, vehicles, positions, radius_m, lower=False)


def _column(vehicle, vehicles, positions, radius_m: float, lower: bool) -> list[str]:
    centre = positions[vehicle]
    out = []
    for v in vehicles:
        p = positions.get(v)
        if v == vehicle or p is None:
            continue
        side = p[2] < centre[2] if lower else p[2] > centre[2]
        if side and math.hypot(p[0] - centre[0], p[1] - centre[1]) < radius_m:
            out.append(v)
    return out
