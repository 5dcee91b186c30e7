"""Validated flight setup: ``load_config(path) -> FlightConfig``; errors via ``format_error``.

A flight setup is one TOML file (``schema_version = 1``); see ``config/tight_istack.toml`` for
every key with its unit. Tables are typed in ``tables.py``, the root and its look-ups in
``flight.py``, checks across tables in ``checks.py``, against the file system in
``checks_paths.py``, reading in ``load.py``.
"""

from groundstation.config.flight import FlightConfig
from groundstation.config.load import SCHEMA_VERSION, format_error, load_config
from groundstation.config.tables import (
    BusSettings,
    CurveKeys,
    FormationConfig,
    Geofence,
    LoggingSettings,
    MocapSettings,
    RadioConfig,
    Separation,
    SupervisorSettings,
    ThrustCalibration,
    TrajectorySettings,
    VehicleConfig,
    ViewerSettings,
)
from models.schema import ConfigError

__all__ = [
    "SCHEMA_VERSION",
    "BusSettings",
    "ConfigError",
    "CurveKeys",
    "FlightConfig",
    "FormationConfig",
    "Geofence",
    "LoggingSettings",
    "MocapSettings",
    "RadioConfig",
    "Separation",
    "SupervisorSettings",
    "ThrustCalibration",
    "TrajectorySettings",
    "VehicleConfig",
    "ViewerSettings",
    "format_error",
    "load_config",
]
