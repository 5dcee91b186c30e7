"""Reading a flight setup file into a :class:`FlightConfig`, and the one-line error text."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.config.checks import check_flight
from groundstation.config.checks_paths import check_paths
from groundstation.config.flight import FlightConfig
from groundstation.config.tables import (
    BusSettings,
    FormationConfig,
    LoggingSettings,
    MocapSettings,
    RadioConfig,
    SupervisorSettings,
    TrajectorySettings,
    VehicleConfig,
    ViewerSettings,
)
from groundstation.control.settings import ControllerSettings
from models import params
from models.downwash_table import load_table
from models.plant.settings import PlantSettings
from models.schema import ConfigError, build, check_schema_version, merged, read_toml

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class _FlightFile:
    """The file as written: controllers still raw tables (merged per vehicle later)."""

    schema_version: int
    vehicles: dict[str, VehicleConfig]
    radios: dict[str, RadioConfig]
    formation: FormationConfig
    trajectory: TrajectorySettings
    supervisor: SupervisorSettings
    controllers: dict[str, Any] = field(default_factory=dict)
    plant: PlantSettings = field(default_factory=PlantSettings)
    mocap: MocapSettings = field(default_factory=MocapSettings)
    bus: BusSettings = field(default_factory=BusSettings)
    logging: LoggingSettings = field(default_factory=LoggingSettings)
    viewer: ViewerSettings = field(default_factory=ViewerSettings)


def load_config(path: str | Path) -> FlightConfig:
    """Load and validate a flight setup; any fault is one ConfigError naming file and key."""
    path = Path(path).resolve()
    try:
        data = read_toml(path)
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, "", f"cannot read ({exc.__class__.__name__})") from None
    check_schema_version(data, path, SCHEMA_VERSION)
    raw = build(_FlightFile, data, path)
    controllers = _controllers(raw.controllers, raw.vehicles, path)
    base = path.parent
    cfg = FlightConfig(
        source=path,
        vehicles=raw.vehicles,
        radios=raw.radios,
        formation=raw.formation,
        trajectory=raw.trajectory,
        controllers=controllers,
        supervisor=raw.supervisor,
        plant=raw.plant,
        mocap=_resolved(raw.mocap, base),
        bus=_resolved(raw.bus, base),
        logging=_resolved(raw.logging, base),
        viewer=_resolved(raw.viewer, base),
    )
    tables = {name for name in raw.controllers if name != "default"}
    check_flight(cfg, tables, params.environment().gravity_m_s2)
    check_paths(cfg)
    return cfg


def format_error(err: ConfigError) -> str:
    """One line for the user: ``config error: <file>: <key>: <reason>`` (no traceback)."""
    reason = " ".join(err.reason.split())
    return f"config error: {err.file}: {err.key or '<file>'}: {reason}"


def _controllers(
    tables: dict[str, Any], vehicles: dict[str, VehicleConfig], file: Path
) -> dict[str, ControllerSettings]:
    for name, table in tables.items():
        if name != "default" and name not in vehicles:
            known = ", ".join(vehicles)
            raise ConfigError(
                file, f"controllers.{name}", f"no such vehicle (vehicles: {known}; or default)"
            )
        if not isinstance(table, dict):
            raise ConfigError(file, f"controllers.{name}", "must be a table")
    default = tables.get("default", {})
    build(ControllerSettings, default, file, "controllers.default")
    out = {}
    for name in vehicles:
        table = name if "downwash_file" in tables.get(name, {}) else "default"
        settings = build(
            ControllerSettings, merged(default, tables.get(name, {})), file, f"controllers.{name}"
        )
        out[name] = _with_downwash_table(settings, file, f"controllers.{table}.downwash_file")
    return out


def _with_downwash_table(settings: ControllerSettings, file: Path, key: str):
    """``settings`` with its downwash_file made absolute (from the config's directory), the
    table read and checked once here: a fault is one ConfigError naming the key."""
    if settings.downwash_file is None:
        return settings
    path = checked_table(file, key, settings.downwash_file)
    return dataclasses.replace(settings, downwash_file=path)


def checked_table(file: Path, key: str, value: str | Path) -> Path:
    """A DW table named at ``key`` of ``file`` (relative to its directory), read and checked:
    any fault is one ConfigError naming ``file`` and ``key``, then the table's own."""
    path = (file.parent / value).resolve()
    try:
        load_table(path)
    except ConfigError as exc:
        raise ConfigError(file, key, f"{exc.file}: {exc.key or '<file>'}: {exc.reason}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(file, key, f"{path}: cannot read ({exc.__class__.__name__})") from None
    return path


def _resolved(table: Any, base: Path) -> Any:
    """``table`` with every relative Path field (nested tables included) made absolute."""
    changes = {}
    for f in dataclasses.fields(table):
        value = getattr(table, f.name)
        if isinstance(value, Path):
            changes[f.name] = (base / value).resolve()
        elif dataclasses.is_dataclass(value):
            changes[f.name] = _resolved(value, base)
    return dataclasses.replace(table, **changes) if changes else table
