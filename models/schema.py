"""Strict TOML-to-dataclass loading shared by the model parameter files and the project config.

A schema is a frozen dataclass whose fields carry their type and, optionally, bounds in
``field(metadata=...)``. :func:`build` turns a TOML mapping into that dataclass, rejecting
unknown keys, missing keys, wrong types and out-of-range values with a :class:`ConfigError`
that names the file, the dotted key and the reason. A ``Path`` field takes a string;
:func:`merged` lays one table over another (per-vehicle tables over a default).
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration or parameter file is invalid: one file, one key, one reason."""

    def __init__(self, file: str | Path, key: str, reason: str) -> None:
        self.file = str(file)
        self.key = key
        self.reason = reason
        super().__init__(f"{self.file}: {key or '<file>'}: {reason}")


def bounded(
    default: Any = dataclasses.MISSING,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    length: int | None = None,
    doc: str = "",
) -> Any:
    """A dataclass field with numeric bounds (applied to every element of a list) and a doc."""
    meta = {"ge": ge, "gt": gt, "le": le, "lt": lt, "length": length, "doc": doc}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    if isinstance(default, list | dict):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a syntax error becomes a ConfigError naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(path, "", "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "", f"not valid TOML ({exc})") from None


def check_schema_version(data: dict[str, Any], file: str | Path, supported: int) -> None:
    """Require ``schema_version = supported`` at the top of a file."""
    version = data.get("schema_version")
    if version is None:
        raise ConfigError(
            file, "schema_version", f"missing; this project reads version {supported}"
        )
    if version != supported:
        raise ConfigError(
            file, "schema_version", f"is {version!r}; this project reads version {supported}"
        )


def build(cls: type[T], data: Any, file: str | Path, prefix: str = "") -> T:
    """Build dataclass ``cls`` from mapping ``data``, validating every key."""
    if not isinstance(data, dict):
        raise ConfigError(file, prefix, f"must be a table, got {_kind(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            allowed = ", ".join(sorted(fields))
            raise ConfigError(file, _join(prefix, key), f"unknown key (allowed: {allowed})")
    hints = typing.get_type_hints(cls)
    values = {}
    for name, f in fields.items():
        key = _join(prefix, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(file, key, "missing required key")
            continue
        values[name] = _convert(hints[name], data[name], file, key, f.metadata)
    return cls(**values)


def _convert(tp: Any, value: Any, file: str | Path, key: str, meta: Any) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _convert(inner[0], value, file, key, meta)
    if origin is typing.Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ConfigError(file, key, f"is {value!r}; must be one of {choices}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, list):
            raise ConfigError(file, key, f"must be a list, got {_kind(value)}")
        length = meta.get("length") if meta else None
        if length is not None and len(value) != length:
            raise ConfigError(file, key, f"must have {length} elements, got {len(value)}")
        elem = args[0] if args else Any
        items = [_convert(elem, v, file, f"{key}[{i}]", meta) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(file, key, f"must be a table, got {_kind(value)}")
        return {k: _convert(args[1], v, file, _join(key, k), meta) for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return build(tp, value, file, key)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(file, key, f"must be a number, got {_kind(value)}")
        _check_bounds(float(value), file, key, meta)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(file, key, f"must be an integer, got {_kind(value)}")
        _check_bounds(value, file, key, meta)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(file, key, f"must be true or false, got {_kind(value)}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(file, key, f"must be a string, got {_kind(value)}")
        return value
    if tp is Path:
        if not isinstance(value, str):
            raise ConfigError(file, key, f"must be a path string, got {_kind(value)}")
        if not value:
            raise ConfigError(file, key, "must not be an empty path")
        return Path(value).expanduser()
    return value


def merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on top, tables merged key by key (neither is modified)."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def _check_bounds(value: float, file: str | Path, key: str, meta: Any) -> None:
    if not meta:
        return
    if value != value:
        raise ConfigError(file, key, "must not be NaN")
    checks = (
        ("ge", lambda b: value >= b, ">="),
        ("gt", lambda b: value > b, ">"),
        ("le", lambda b: value <= b, "<="),
        ("lt", lambda b: value < b, "<"),
    )
    for name, ok, sym in checks:
        bound = meta.get(name)
        if bound is not None and not ok(bound):
            raise ConfigError(file, key, f"is {value}; must be {sym} {bound}")


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _kind(value: Any) -> str:
    names = {
        dict: "a table",
        list: "a list",
        str: "a string",
        bool: "a boolean",
        int: "an integer",
        float: "a number",
    }
    return names.get(type(value), type(value).__name__)
