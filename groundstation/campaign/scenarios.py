"""Scenario files: a base flight setup with some of its tables laid over (``load_scenario``).

A scenario file (``config/scenarios/*.toml``, ``schema_version = 1``) names a base flight setup
(``base``, relative to the scenario file) and overrides tables of it key by key:
``[formation]`` (name, centre, slots), ``[trajectory]``, ``[supervisor]`` and ``[plant]``. The
merged tables are built with the same dataclasses and checks as a flight setup
(groundstation.config), so an unknown key or a bad value is one ConfigError naming the scenario
file and the key.

Roles follow the slots' heights: with three vehicles the highest slot is ``top``, then
``centre``, then ``bottom`` (two: ``top``, ``bottom``; more: ``middle1``...). Campaigns assign
controllers to roles, so one campaign fits scenarios whose vehicles are named differently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from groundstation.config import FlightConfig, load_config
from groundstation.config.checks import check_flight
from groundstation.config.tables import FormationConfig, SupervisorSettings, TrajectorySettings
from models import params
from models.plant.settings import PlantSettings
from models.schema import ConfigError, build, check_schema_version, merged, read_toml

SCHEMA_VERSION = 1
OVERRIDABLE = {
    "formation": FormationConfig,
    "trajectory": TrajectorySettings,
    "supervisor": SupervisorSettings,
    "plant": PlantSettings,
}


@dataclass(frozen=True)
class _ScenarioFile:
    schema_version: int
    base: Path
    description: str = ""
    formation: dict[str, Any] = field(default_factory=dict)
    trajectory: dict[str, Any] = field(default_factory=dict)
    supervisor: dict[str, Any] = field(default_factory=dict)
    plant: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Geometry:
    """Vertical gaps between consecutive roles and the top-to-next horizontal offset [m].

    ``z1_m``: top to the next one down, ``z2_m``: that one to the next (nan with fewer than
    three vehicles), ``r_m``: horizontal distance of the top slot from the next one down.
    """

    z1_m: float
    z2_m: float
    r_m: float


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: its name (the file stem), the flight it flies and its roles."""

    name: str
    path: Path
    description: str
    config: FlightConfig
    roles: dict[str, str]  # role -> vehicle, top first

    @property
    def geometry(self) -> Geometry:
        slots = [self.config.formation.slots[v] for v in self.roles.values()]
        gaps = [a[2] - b[2] for a, b in zip(slots, slots[1:], strict=False)]
        r = math.dist(slots[0][:2], slots[1][:2]) if len(slots) > 1 else math.nan
        return Geometry(gaps[0] if gaps else math.nan, gaps[1] if len(gaps) > 1 else math.nan, r)

    def role_of(self, vehicle: str) -> str:
        return next(role for role, name in self.roles.items() if name == vehicle)


def role_names(n: int) -> tuple[str, ...]:
    """Role names of n vehicles, highest slot first."""
    if n == 1:
        return ("solo",)
    if n == 3:
        return ("top", "centre", "bottom")
    return ("top", *(f"middle{i}" for i in range(1, n - 1)), "bottom")


def load_scenario(
    path: str | Path,
    extra: dict[str, dict[str, Any]] | None = None,
    extra_file: str | Path | None = None,
) -> Scenario:
    """Load and check a scenario file; ``extra`` tables (e.g. a campaign's ``[trajectory]``)
    are laid over the scenario's after it, their errors naming ``extra_file``."""
    path = Path(path).resolve()
    data = read_toml(path)
    check_schema_version(data, path, SCHEMA_VERSION)
    sf = build(_ScenarioFile, data, path)
    base = (path.parent / sf.base).resolve()
    if not base.is_file():
        raise ConfigError(path, "base", f"flight setup not found: {base}")
    config = load_config(base)
    raw = read_toml(base)
    own = {key: getattr(sf, key) for key in OVERRIDABLE}
    tables = _overlay({key: raw.get(key, {}) for key in OVERRIDABLE}, own, path)
    extra = extra or {}
    unknown = sorted(set(extra) - set(OVERRIDABLE))
    if unknown:
        allowed = ", ".join(sorted(OVERRIDABLE))
        raise ConfigError(extra_file or path, unknown[0], f"cannot override (allowed: {allowed})")
    tables = _overlay(tables, extra, Path(extra_file or path))
    changed = {key for key in OVERRIDABLE if own[key] or extra.get(key)}
    built = {key: build(OVERRIDABLE[key], tables[key], path, key) for key in changed}
    config = replace(config, source=path, **built)
    vehicle_tables = {n for n in raw.get("controllers", {}) if n != "default"}
    check_flight(config, vehicle_tables, params.environment().gravity_m_s2)
    return Scenario(
        path.name.removesuffix(".toml"), path, sf.description, config, _roles(config, path)
    )


def _overlay(
    tables: dict[str, dict[str, Any]], over: dict[str, dict[str, Any]], file: Path
) -> dict[str, dict[str, Any]]:
    out = dict(tables)
    for key, table in over.items():
        if not isinstance(table, dict):
            raise ConfigError(file, key, "must be a table")
        if table:
            out[key] = merged(out.get(key, {}), table)
            build(OVERRIDABLE[key], out[key], file, key)
    return out


def _roles(config: FlightConfig, file: Path) -> dict[str, str]:
    slots = config.formation.slots
    order = sorted(config.vehicle_names, key=lambda v: -slots[v][2])
    for a, b in zip(order, order[1:], strict=False):
        if math.isclose(slots[a][2], slots[b][2], abs_tol=1e-6):
            raise ConfigError(
                file,
                f"formation.slots.{b}",
                f"is as high as slot {a}: roles (top, centre, bottom) need distinct heights",
            )
    return dict(zip(role_names(len(order)), order, strict=True))
