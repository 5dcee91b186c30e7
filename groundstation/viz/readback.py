"""Read a saved recording (.rrd) back: which entities it holds, and their scalar series.

For tests, benchmarks and summaries; uses ``rerun.chunk.RrdReader`` (rerun-sdk 0.41).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun.chunk as rrc

from groundstation.viz import paths


@dataclass(frozen=True)
class RecordingContents:
    """One recording of an .rrd file.

    ``rows`` counts the temporal rows of each entity path (static-only entities have 0),
    paths without the leading ``/``, as :mod:`groundstation.viz.paths` writes them.
    """

    application_id: str
    recording_id: str
    has_blueprint: bool
    rows: dict[str, int]
    _chunks: dict[str, list] = field(repr=False)

    @property
    def entity_paths(self) -> frozenset[str]:
        return frozenset(self.rows)

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        """Flight times (n,) [s] and values (n, k) of a time-series entity, sorted by time."""
        times, values = [], []
        for chunk in self._chunks.get(entity, []):
            batch = chunk.to_record_batch()
            names = batch.schema.names
            if paths.TIMELINE not in names or "Scalars:scalars" not in names:
                continue
            t = batch.column(paths.TIMELINE).cast("int64").to_numpy(zero_copy_only=False)
            times.append(t * 1e-9)
            values.extend(batch.column("Scalars:scalars").to_pylist())
        if not times:
            return np.zeros(0), np.zeros((0, 0))
        t = np.concatenate(times)
        v = np.array(values, dtype=float).reshape(t.size, -1)
        order = np.argsort(t, kind="stable")
        return t[order], v[order]


def read_recording(path: str | Path, recording_id: str | None = None) -> RecordingContents:
    """The recording ``recording_id`` (default: the first) of an .rrd file."""
    reader = rrc.RrdReader(Path(path))
    entries = reader.recordings()
    if recording_id is not None:
        entries = [e for e in entries if e.recording_id == recording_id]
    if not entries:
        raise ValueError(f"{path}: no recording {recording_id or ''}".rstrip())
    entry = entries[0]
    rows: dict[str, int] = defaultdict(int)
    chunks: dict[str, list] = defaultdict(list)
    for chunk in reader.stream(store=entry).to_chunks():
        entity = str(chunk.entity_path).lstrip("/")
        chunks[entity].append(chunk)
        rows[entity] += 0 if chunk.is_static else chunk.num_rows
    return RecordingContents(
        application_id=entry.application_id,
        recording_id=entry.recording_id,
        has_blueprint=bool(reader.blueprints()),
        rows=dict(rows),
        _chunks=dict(chunks),
    )
