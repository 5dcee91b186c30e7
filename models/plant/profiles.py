"""Named plant profiles: ``models/params/plants/<name>.toml``, a ``[plant]`` table each.

A profile is a set of plant settings with a name and its sources in comments (e.g.
"hardware_like", "delayed_wake"); campaigns select one by name (``plant_profile``) and lay
their own ``[plant]`` table over it. The table is checked as PlantSettings when loaded.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from models.params import PARAMS_DIR
from models.plant.settings import PlantSettings
from models.schema import ConfigError, build, check_schema_version, read_toml

PROFILE_DIR = PARAMS_DIR / "plants"
TRAINED_DIR = PARAMS_DIR.parent / "trained"  # models/trained (models.knode.files)
SCHEMA_VERSION = 1
_NAME = re.compile(r"[a-z0-9][a-z0-9_]*")


@dataclass(frozen=True)
class _ProfileFile:
    schema_version: int
    description: str
    plant: dict[str, Any]


def profile_names() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in PROFILE_DIR.glob("*.toml")))


def profile_path(name: str) -> Path:
    return PROFILE_DIR / f"{name}.toml"


def load_profile(name: str) -> dict[str, Any]:
    """The ``[plant]`` table of a profile (a ConfigError names the file and the key)."""
    path = profile_path(name)
    if not _NAME.fullmatch(name) or not path.is_file():
        known = ", ".join(profile_names())
        raise ConfigError(path, "", f"no plant profile {name!r} (profiles: {known})")
    data = read_toml(path)
    check_schema_version(data, path, SCHEMA_VERSION)
    table = build(_ProfileFile, data, path).plant
    build(PlantSettings, table, path, "plant")
    return table


def knode_model_path(
    name: str, seed: int = 0, downwash_file: str | Path = "", nobias: bool = False
) -> Path:
    """The KNODE-DW residual trained on this plant (tools/knode/per_plant.py), by seed; with
    ``downwash_file``, the one trained on that identified table's DW constants
    (``knode_dw_<plant>_on_<table stem>_s<seed>``); ``nobias``: trained without the training
    vehicle's thrust bias (``..._nobias_s<seed>``)."""
    on = f"_on_{Path(downwash_file).stem}" if downwash_file else ""
    return TRAINED_DIR / f"knode_dw_{name}{on}{'_nobias' if nobias else ''}_s{seed}.npz"
