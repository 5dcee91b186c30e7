"""Writing a flight log: one writer per process; rows flushed as appended, or every
``flush_every_s`` (a process on a control loop keeps file writes off its ticks; a crash then
loses at most that window of rows, and the reader drops a partial last row)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from models.flightlog.format import (
    FORMAT_NAME,
    FORMAT_VERSION,
    META_FILE,
    NAME_PATTERN,
    STREAM_COLUMNS,
    UNITS_AND_FRAMES,
)


def _num(value: Any) -> float:
    return float(value)


TEXT_MAX = 10_000
"""Longest text field written [characters]; longer text is cut (the reader's csv module
refuses fields over 131072 characters)."""


def _text(value: Any) -> str:
    """One-line text of at most TEXT_MAX characters: newlines would break the
    one-row-per-line guarantee."""
    text = str(value)
    if len(text) > TEXT_MAX:
        text = text[: TEXT_MAX - 3] + "..."
    return text.replace("\r", " ").replace("\n", " ")


def _vec(values: Iterable[Any], n: int, what: str) -> list[float]:
    out = [float(v) for v in np.asarray(values, dtype=float).ravel()]
    if len(out) != n:
        raise ValueError(f"{what} needs {n} numbers, got {len(out)}")
    return out


def _drop_partial_row(path: Path) -> None:
    """Cut a last line without its newline (a writer killed mid-row), so that a restarted
    writer's rows do not join it into one malformed row."""
    with path.open("rb+") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        if size == 0:
            return
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return
        end = size  # search back, a megabyte at a time, for the last complete line
        while end > 0:
            start = max(end - (1 << 20), 0)
            fh.seek(start)
            cut = fh.read(end - start).rfind(b"\n")
            if cut >= 0:
                fh.truncate(start + cut + 1)
                return
            end = start
        fh.truncate(0)


class FlightLogWriter:
    """Appends rows of one writer (process) to the streams of a flight directory.

    Values are plain Python or numpy numbers and strings. Each row is flushed as written, or,
    with ``flush_every_s`` > 0, once that much time [s, monotonic] has passed since the last
    flush (events are always flushed at once); :meth:`flush` forces it.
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
        flush_every_s: float = 0.0,
    ) -> None:
        if not NAME_PATTERN.match(writer_name):
            raise ValueError(f"writer name {writer_name!r}: use letters, digits, _ and - only")
        self.directory = Path(directory)
        self.writer_name = writer_name
        self.directory.mkdir(parents=True, exist_ok=True)
        self.append = append
        self._files: dict[str, tuple[io.TextIOWrapper, Any]] = {}
        self.flush_every_s = flush_every_s
        self._flushed_s = time.monotonic()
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
            if not new:
                _drop_partial_row(path)
                new = path.stat().st_size == 0  # nothing complete was left, not even the header
            buffering = 1 if self.flush_every_s <= 0.0 else 1 << 16
            fh = path.open("a", newline="", encoding="utf-8", buffering=buffering)
            writer = csv.writer(fh, lineterminator="\n")
            if new:
                writer.writerow(STREAM_COLUMNS[stream])
            entry = (fh, writer)
            self._files[stream] = entry
        fh, writer = entry
        writer.writerow(row)
        if self.flush_every_s <= 0.0 or stream == "events":
            fh.flush()
        elif time.monotonic() - self._flushed_s >= self.flush_every_s:
            self.flush()

    def flush(self) -> None:
        """Write every buffered row out now."""
        for fh, _ in self._files.values():
            fh.flush()
        self._flushed_s = time.monotonic()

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
        tick_t_s: float = math.nan,
    ) -> None:
        """One command: collective thrust [N], body rates [rad/s], status, the time stamp of
        the state it was computed from, and the start of the control tick that made it
        (``t_s`` is when it was handed to the link)."""
        self._row(
            "commands",
            [_num(t_s), _text(vehicle), _num(thrust_n)]
            + _vec(body_rates_rad_s, 3, "body_rates_rad_s")
            + [_text(status), _num(state_t_s), _num(tick_t_s)],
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
