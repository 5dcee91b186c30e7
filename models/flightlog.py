"""Flight logs: one format for simulated flights, hardware flights and training data.

A flight is a directory (format described in docs/flightlog.md):

- ``meta.json``: format name and version, flight id, vehicles, formation, controllers, units
  and frames, and the column list of every stream. Written once, atomically.
- ``<stream>.<writer>.csv`` for stream in states, commands, references, timing, events: one
  file per stream and writer, so several processes can log one flight without sharing a file.
  A header row names the columns (units in the names), then one row per sample.

Every row is written and flushed to the operating system as it is appended, so a process
killed mid-flight loses at most the row being written; the reader drops a truncated last line.
The files are plain CSV and JSON: the standard ``csv`` and ``json`` modules read them.

Frames and units: positions and velocities in the world frame W (z up) [m, m/s]; quaternions
``[qx, qy, qz, qw]`` rotating body to world; body rates in the body frame [rad/s]; thrust [N];
times on the flight clock [s].
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_NAME = "tight-formation-flightlog"
FORMAT_VERSION = 1
META_FILE = "meta.json"

STREAM_COLUMNS: dict[str, tuple[str, ...]] = {
    "states": (
        "t_s", "vehicle", "source",
        "px_m", "py_m", "pz_m", "vx_m_s", "vy_m_s", "vz_m_s",
        "qx", "qy", "qz", "qw", "wx_rad_s", "wy_rad_s", "wz_rad_s",
    ),
    "commands": (
        "t_s", "vehicle", "thrust_n", "wx_rad_s", "wy_rad_s", "wz_rad_s", "status", "state_t_s",
    ),
    "references": ("t_s", "vehicle", "px_m", "py_m", "pz_m", "vx_m_s", "vy_m_s", "vz_m_s"),
    "timing": (
        "t_s", "vehicle", "solve_ms", "period_ms", "late_ticks", "mocap_to_command_ms", "status",
    ),
    "events": ("t_s", "source", "vehicle", "kind", "detail"),
}  # fmt: skip
TEXT_COLUMNS = frozenset({"vehicle", "source", "status", "kind", "detail"})
INT_COLUMNS = frozenset({"late_ticks"})

UNITS_AND_FRAMES = {
    "time": "t_s and state_t_s: seconds on the flight clock",
    "position": "px_m, py_m, pz_m: metres, world frame W, z up",
    "velocity": "vx_m_s, vy_m_s, vz_m_s: m/s, world frame W",
    "quaternion": "qx, qy, qz, qw: unit quaternion rotating body to world, scalar last",
    "body_rates": "wx_rad_s, wy_rad_s, wz_rad_s: rad/s, body frame",
    "thrust": "thrust_n: collective thrust, newtons",
    "timing": "solve_ms, period_ms, mocap_to_command_ms: milliseconds; late_ticks: count",
}

_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")
_FILE = re.compile(r"^(?P<stream>[a-z]+)\.(?P<writer>[A-Za-z0-9_\-]+)\.csv$")


class FlightLogError(ValueError):
    """A flight log is malformed: names the file and the problem."""


def flight_meta(
    flight_id: str,
    vehicles: Mapping[str, Mapping[str, Any]],
    formation: Mapping[str, Any] | None = None,
    controllers: Mapping[str, str] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """Metadata for ``meta.json``.

    vehicles: name -> e.g. {"mass_kg": 0.034, "radio": "radio://0/80/2M/E7E7E7E701"};
    formation: e.g. {"name": "stacked", "slots": {name: [x, y, z]}};
    controllers: vehicle -> variant name. ``extra`` keys are stored as given (JSON values).
    """
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "flight_id": flight_id,
        "vehicles": {k: dict(v) for k, v in vehicles.items()},
        "formation": dict(formation or {}),
        "controllers": dict(controllers or {}),
        "units_and_frames": UNITS_AND_FRAMES,
        "streams": {k: list(v) for k, v in STREAM_COLUMNS.items()},
    }
    meta.update(extra)
    return meta


def _num(value: Any) -> float:
    return float(value)


def _text(value: Any) -> str:
    """One-line text: newlines would break the one-row-per-line guarantee."""
    return str(value).replace("\r", " ").replace("\n", " ")


def _vec(values: Iterable[Any], n: int, what: str) -> list[float]:
    out = [float(v) for v in np.asarray(values, dtype=float).ravel()]
    if len(out) != n:
        raise ValueError(f"{what} needs {n} numbers, got {len(out)}")
    return out


class FlightLogWriter:
    """Appends rows of one writer (process) to the streams of a flight directory.

    Values are plain Python or numpy numbers and strings. Each row is flushed as written.
    With ``meta`` (a mapping, e.g. from :func:`flight_meta`) the writer writes ``meta.json``
    atomically; exactly one writer of a flight should pass it. A stream file of this writer
    that already exists is an error unless ``append`` (e.g. a restarted process continuing
    its flight).
    """

    def __init__(
        self,
        directory: str | Path,
        writer_name: str,
        meta: Mapping[str, Any] | None = None,
        append: bool = False,
    ) -> None:
        if not _NAME.match(writer_name):
            raise ValueError(f"writer name {writer_name!r}: use letters, digits, _ and - only")
        self.directory = Path(directory)
        self.writer_name = writer_name
        self.directory.mkdir(parents=True, exist_ok=True)
        self.append = append
        self._files: dict[str, tuple[io.TextIOWrapper, Any]] = {}
        if meta is not None:
            self.write_meta(meta)

    def write_meta(self, meta: Mapping[str, Any]) -> None:
        full = dict(meta)
        full.setdefault("format", FORMAT_NAME)
        full.setdefault("format_version", FORMAT_VERSION)
        full.setdefault("streams", {k: list(v) for k, v in STREAM_COLUMNS.items()})
        full.setdefault("units_and_frames", UNITS_AND_FRAMES)
        tmp = self.directory / f".{META_FILE}.{self.writer_name}.tmp"
        tmp.write_text(json.dumps(full, indent=2, sort_keys=True, allow_nan=False) + "\n")
        os.replace(tmp, self.directory / META_FILE)

    def _row(self, stream: str, row: list[Any]) -> None:
        entry = self._files.get(stream)
        if entry is None:
            path = self.directory / f"{stream}.{self.writer_name}.csv"
            new = not path.exists() or path.stat().st_size == 0
            if not new and not self.append:
                raise FileExistsError(f"{path} exists; pass append=True to continue it")
            fh = path.open("a", newline="", encoding="utf-8", buffering=1)
            writer = csv.writer(fh, lineterminator="\n")
            if new:
                writer.writerow(STREAM_COLUMNS[stream])
            entry = (fh, writer)
            self._files[stream] = entry
        fh, writer = entry
        writer.writerow(row)
        fh.flush()

    def append_state(
        self,
        t_s: float,
        vehicle: str,
        position_m,
        velocity_m_s,
        quaternion_xyzw,
        body_rates_rad_s=(0.0, 0.0, 0.0),
        source: str = "mocap",
    ) -> None:
        """One state sample: world position/velocity, xyzw quaternion, body rates."""
        self._row(
            "states",
            [_num(t_s), _text(vehicle), _text(source)]
            + _vec(position_m, 3, "position_m")
            + _vec(velocity_m_s, 3, "velocity_m_s")
            + _vec(quaternion_xyzw, 4, "quaternion_xyzw")
            + _vec(body_rates_rad_s, 3, "body_rates_rad_s"),
        )

    def append_state_vector(self, t_s: float, vehicle: str, x, source: str = "mocap") -> None:
        """One state sample from a 10-state (rates logged as 0) or 13-state array."""
        x = np.asarray(x, dtype=float).ravel()
        if x.size not in (10, 13):
            raise ValueError(f"state vector needs 10 or 13 numbers, got {x.size}")
        rates = x[10:13] if x.size == 13 else np.zeros(3)
        self.append_state(t_s, vehicle, x[0:3], x[3:6], x[6:10], rates, source)

    def append_command(
        self,
        t_s: float,
        vehicle: str,
        thrust_n: float,
        body_rates_rad_s,
        status: str = "ok",
        state_t_s: float = math.nan,
    ) -> None:
        """One command: collective thrust [N], body rates [rad/s], status, state time stamp."""
        self._row(
            "commands",
            [_num(t_s), _text(vehicle), _num(thrust_n)]
            + _vec(body_rates_rad_s, 3, "body_rates_rad_s")
            + [_text(status), _num(state_t_s)],
        )

    def append_reference(self, t_s: float, vehicle: str, position_m, velocity_m_s) -> None:
        self._row(
            "references",
            [_num(t_s), _text(vehicle)]
            + _vec(position_m, 3, "position_m")
            + _vec(velocity_m_s, 3, "velocity_m_s"),
        )

    def append_timing(
        self,
        t_s: float,
        vehicle: str,
        solve_ms: float,
        period_ms: float,
        late_ticks: int,
        mocap_to_command_ms: float,
        status: str = "ok",
    ) -> None:
        self._row(
            "timing",
            [
                _num(t_s),
                _text(vehicle),
                _num(solve_ms),
                _num(period_ms),
                int(late_ticks),
                _num(mocap_to_command_ms),
                _text(status),
            ],
        )

    def append_event(
        self, t_s: float, source: str, kind: str, vehicle: str = "", detail: str = ""
    ) -> None:
        self._row("events", [_num(t_s), _text(source), _text(vehicle), _text(kind), _text(detail)])

    def close(self) -> None:
        for fh, _ in self._files.values():
            fh.close()
        self._files.clear()

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- reading --------------------------------------------------------------------------------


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
    text = path.read_text(encoding="utf-8")
    dropped = 0
    if text and not text.endswith("\n"):
        cut = text.rfind("\n")
        text = text[: cut + 1] if cut >= 0 else ""
        dropped = 1
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return [], [], dropped
    return rows[0], rows[1:], dropped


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
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise FlightLogError(f"{meta_path}: not valid JSON ({exc})") from None
        version = meta.get("format_version")
        if version != FORMAT_VERSION:
            raise FlightLogError(
                f"{meta_path}: format_version is {version!r}; this reader reads {FORMAT_VERSION}"
            )
    parts: dict[str, list[dict[str, np.ndarray]]] = {s: [] for s in STREAM_COLUMNS}
    dropped = 0
    for path in sorted(directory.glob("*.csv")):
        m = _FILE.match(path.name)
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
