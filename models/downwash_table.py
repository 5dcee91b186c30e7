"""Identified DW constants: a controller-constants table (TOML) that a config can point to
(``[controllers.<v>] downwash_file``), written by tools.identify_downwash.

The table replaces the drag constants (C_D, S) of the controller set and, when it has a
``[jet]`` table, the jet's B d and z0; everything else (U_H, quadrature, gates) stays as in
models/params/downwash.toml. ``[fit]`` says where the numbers came from (logs, method,
intervals); it is checked for shape but never used by a controller.

    schema_version = 1
    [drag]
    drag_coefficient = 1.36
    spread = 0.069
    [fit]
    logs = ["runs/ident/train/stacked_0.30_s0", ...]
    ...
    [fit.interval95]
    drag_coefficient = [1.21, 1.51]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cache
from pathlib import Path

from models import params
from models.params import DownwashParams, DragSet
from models.schema import ConfigError, bounded, build, check_schema_version, read_toml

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class JetOverride:
    b_d: float = bounded(gt=0.0)
    z0: float = bounded(lt=0.0)


@dataclass(frozen=True)
class FitProvenance:
    """Where the constants came from (free text and numbers; for people, not controllers)."""

    method: str = ""
    logs: tuple[str, ...] = ()
    source: str = ""
    samples: int = bounded(0, ge=0)
    free: tuple[str, ...] = ()
    rms_residual_m_s2: float = bounded(0.0, ge=0.0)
    interval95: dict[str, tuple[float, ...]] = field(default_factory=dict)
    code: str = ""


@dataclass(frozen=True)
class _TableFile:
    schema_version: int
    drag: DragSet
    jet: JetOverride | None = None
    fit: FitProvenance = field(default_factory=FitProvenance)


@dataclass(frozen=True)
class DownwashTable:
    drag: DragSet
    jet: JetOverride | None
    fit: FitProvenance


def load_table(path: str | Path) -> DownwashTable:
    """Read and check a table; any fault is a ConfigError naming ``path`` and the key."""
    data = read_toml(path)
    check_schema_version(data, path, SCHEMA_VERSION)
    parsed = build(_TableFile, data, path)
    drag = parsed.drag
    numbers = {"drag.drag_coefficient": drag.drag_coefficient, "drag.spread": drag.spread}
    if parsed.jet is not None:
        numbers.update({"jet.b_d": parsed.jet.b_d, "jet.z0": parsed.jet.z0})
    for key, value in numbers.items():
        if not math.isfinite(value):
            raise ConfigError(path, key, f"must be finite, got {value}")
    for key, pair in parsed.fit.interval95.items():
        if len(pair) != 2 or not pair[0] <= pair[1]:
            raise ConfigError(path, f"fit.interval95.{key}", "must be [low, high], low <= high")
    return DownwashTable(parsed.drag, parsed.jet, parsed.fit)


def apply_table(base: DownwashParams, table: DownwashTable) -> DownwashParams:
    """``base`` with the table's drag constants (and jet constants, if it has them)."""
    jet = base.jet if table.jet is None else replace(base.jet, b_d=table.jet.b_d, z0=table.jet.z0)
    return replace(base, drag=table.drag, jet=jet)


@cache
def controller_downwash(downwash_set: params.DragSetName, file: Path | None) -> DownwashParams:
    """The DW constants of a controller: the named set, or the identified table ``file``."""
    base = params.downwash(downwash_set)
    return base if file is None else apply_table(base, load_table(file))


def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def table_text(table: DownwashTable, header: str = "") -> str:
    """The TOML text of a table (``header``: comment lines put first)."""
    lines = [f"# {h}" for h in header.splitlines()] + [f"schema_version = {SCHEMA_VERSION}", ""]
    lines += ["[drag]", f"drag_coefficient = {table.drag.drag_coefficient!r}"]
    lines += [f"spread = {table.drag.spread!r}", ""]
    if table.jet is not None:
        lines += ["[jet]", f"b_d = {table.jet.b_d!r}", f"z0 = {table.jet.z0!r}", ""]
    fit = table.fit
    lines.append("[fit]")
    for name in ("method", "logs", "source", "samples", "free", "rms_residual_m_s2", "code"):
        lines.append(f"{name} = {_toml_value(getattr(fit, name))}")
    lines += ["", "[fit.interval95]"]
    lines += [f"{k} = {_toml_value(list(v))}" for k, v in fit.interval95.items()]
    return "\n".join(lines) + "\n"
