"""Reading a flight directory: every writer's files merged, a truncated last row dropped."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from models.flightlog.format import (
    FILE_PATTERN,
    FORMAT_VERSION,
    INT_COLUMNS,
    META_FILE,
    STREAM_COLUMNS,
    TEXT_COLUMNS,
    FlightLogError,
)


@dataclass(frozen=True)
class LogEvent:
    t_s: float
    source: str
    vehicle: str
    kind: str
    detail: str


_STATE_X = STREAM_COLUMNS["states"][3:]
_COMMAND_U = ("thrust_n", "wx_rad_s", "wy_rad_s", "wz_rad_s")
_REFERENCE = STREAM_COLUMNS["references"][2:]


@dataclass(frozen=True)
class FlightLog:
    """A flight directory read back: ``tables[stream][column]`` are numpy arrays sorted by t_s.

    Rows of every writer of a stream are merged (stable sort on t_s). Text columns are numpy
    arrays of str.
    """

    directory: Path
    meta: dict[str, Any]
    tables: dict[str, dict[str, np.ndarray]] = field(repr=False)
    dropped_partial_rows: int = 0

    def _rows(self, stream: str, vehicle: str) -> dict[str, np.ndarray]:
        table = self.tables[stream]
        keep = table["vehicle"] == vehicle
        return {k: v[keep] for k, v in table.items()}

    def vehicles(self) -> list[str]:
        """Names of the vehicles with any state or command rows (and those in meta)."""
        names = set(self.meta.get("vehicles", {}))
        for stream in ("states", "commands"):
            names.update(str(v) for v in self.tables[stream]["vehicle"])
        return sorted(names)

    def sources(self, vehicle: str) -> list[str]:
        """State sources logged for a vehicle (e.g. "mocap", "plant")."""
        return sorted(set(self._rows("states", vehicle)["source"].tolist()))

    def states(self, vehicle: str, source: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """times (n,) and states (n, 13) [p, v, q xyzw, body rates] of one vehicle.

        ``source=None`` needs exactly one source for the vehicle.
        """
        rows = self._rows("states", vehicle)
        if source is None:
            found = sorted(set(rows["source"].tolist()))
            if len(found) > 1:
                raise FlightLogError(
                    f"{self.directory}: vehicle {vehicle!r} has states from {found}; pass source="
                )
        else:
            keep = rows["source"] == source
            rows = {k: v[keep] for k, v in rows.items()}
        return rows["t_s"], np.stack([rows[c] for c in _STATE_X], axis=-1).reshape(-1, 13)

    def commands(self, vehicle: str) -> tuple[np.ndarray, np.ndarray]:
        """times (n,) and inputs (n, 4) [thrust N, wx, wy, wz rad/s] of one vehicle."""
        rows = self._rows("commands", vehicle)
        return rows["t_s"], np.stack([rows[c] for c in _COMMAND_U], axis=-1).reshape(-1, 4)

    def command_status(self, vehicle: str) -> np.ndarray:
        return self._rows("commands", vehicle)["status"]

    def references(self, vehicle: str) -> tuple[np.ndarray, np.ndarray]:
        """times (n,) and references (n, 6) [p, v] of one vehicle."""
        rows = self._rows("references", vehicle)
        return rows["t_s"], np.stack([rows[c] for c in _REFERENCE], axis=-1).reshape(-1, 6)

    def timing(self, vehicle: str) -> dict[str, np.ndarray]:
        return self._rows("timing", vehicle)

    def events(self) -> list[LogEvent]:
        t = self.tables["events"]
        return [
            LogEvent(float(t["t_s"][i]), *(str(t[c][i]) for c in STREAM_COLUMNS["events"][1:]))
            for i in range(t["t_s"].size)
        ]


def _read_rows(path: Path) -> tuple[list[str], list[list[str]], int]:
    """Header and rows of one stream file; a last line without its newline is dropped and
    counted. Text that is not UTF-8 or not CSV (a field over the csv module's limit) is a
    FlightLogError naming the file and the line."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FlightLogError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    dropped = 0
    if text and not text.endswith("\n"):
        cut = text.rfind("\n")
        text = text[: cut + 1] if cut >= 0 else ""
        dropped = 1
    reader = csv.reader(io.StringIO(text))
    try:
        rows = list(reader)
    except csv.Error as exc:
        raise FlightLogError(f"{path}: line {reader.line_num}: {exc}") from None
    if not rows:
        return [], [], dropped
    return rows[0], rows[1:], dropped


def _read_meta(path: Path) -> dict[str, Any]:
    """``meta.json`` checked: UTF-8 JSON, an object, its known keys of their types."""
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise FlightLogError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except json.JSONDecodeError as exc:
        raise FlightLogError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise FlightLogError(f"{path}: must hold a JSON object, not {type(meta).__name__}")
    version = meta.get("format_version")
    if version != FORMAT_VERSION or isinstance(version, bool):
        raise FlightLogError(
            f"{path}: format_version is {version!r}; this reader reads {FORMAT_VERSION}"
        )
    for key, kind in META_TYPES.items():
        if key in meta and not isinstance(meta[key], kind):
            raise FlightLogError(
                f"{path}: {key} must be a JSON {_JSON_NAME[kind]}, not {type(meta[key]).__name__}"
            )
    for key, shape in META_NUMBERS.items():
        if key in meta and not _numbers(meta[key], shape):
            raise FlightLogError(f"{path}: {key} must be {shape} numbers")
    return meta


META_TYPES: dict[str, type] = {
    "flight_id": str,
    "vehicles": dict,
    "formation": dict,
    "controllers": dict,
    "streams": dict,
    "units_and_frames": dict,
}
META_NUMBERS = {"separation_m": "2", "geofence_m": "2 x 3"}
_JSON_NAME = {str: "string", dict: "object"}


def _numbers(value: Any, shape: str) -> bool:
    """True when ``value`` is a list of numbers of ``shape`` ("2", "2 x 3")."""
    sizes = [int(n) for n in shape.split(" x ")]
    if not isinstance(value, list) or len(value) != sizes[0]:
        return False
    if len(sizes) == 1:
        return all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    return all(_numbers(v, " x ".join(map(str, sizes[1:]))) for v in value)


def _column(name: str, values: list[str], path: Path) -> np.ndarray:
    if name in TEXT_COLUMNS:
        return np.array(values, dtype=str)
    try:
        if name in INT_COLUMNS:
            return np.array([int(v) for v in values], dtype=np.int64)
        return np.array([float(v) for v in values], dtype=float)
    except ValueError as exc:
        raise FlightLogError(f"{path}: column {name!r}: {exc}") from None


def _empty_table(stream: str) -> dict[str, np.ndarray]:
    return {c: _column(c, [], Path()) for c in STREAM_COLUMNS[stream]}


def read_flight_log(directory: str | Path) -> FlightLog:
    """Read and merge every writer's files of a flight directory.

    A truncated last line (a writer killed mid-row) is dropped and counted; any other
    malformed row raises :class:`FlightLogError` naming the file.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise FlightLogError(f"{directory}: not a flight directory")
    meta: dict[str, Any] = {}
    meta_path = directory / META_FILE
    if meta_path.exists():
        meta = _read_meta(meta_path)
    parts: dict[str, list[dict[str, np.ndarray]]] = {s: [] for s in STREAM_COLUMNS}
    dropped = 0
    for path in sorted(directory.glob("*.csv")):
        m = FILE_PATTERN.match(path.name)
        if m is None or m["stream"] not in STREAM_COLUMNS:
            continue
        stream = m["stream"]
        header, rows, cut = _read_rows(path)
        dropped += cut
        if not header:
            continue
        expected = list(STREAM_COLUMNS[stream])
        if header != expected:
            raise FlightLogError(f"{path}: header {header} is not the {stream} header {expected}")
        for i, row in enumerate(rows):
            if len(row) != len(expected):
                raise FlightLogError(
                    f"{path}: row {i + 2} has {len(row)} fields, the header {len(expected)}"
                )
        cols = list(zip(*rows, strict=True)) if rows else [()] * len(expected)
        parts[stream].append(
            {
                name: _column(name, list(vals), path)
                for name, vals in zip(expected, cols, strict=True)
            }
        )
    tables = {}
    for stream, chunks in parts.items():
        if not chunks:
            tables[stream] = _empty_table(stream)
            continue
        merged = {c: np.concatenate([ch[c] for ch in chunks]) for c in STREAM_COLUMNS[stream]}
        order = np.argsort(merged["t_s"], kind="stable")
        tables[stream] = {c: v[order] for c, v in merged.items()}
    return FlightLog(directory, meta, tables, dropped)
