"""Flight log -> recording: any flight log (sim or hardware) in the live view's layout.

Whole streams are sent as columns (one ``send_columns`` per entity and quantity), so a
replay costs milliseconds per stream, not per row.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.viz import paths
from groundstation.viz.scene import SceneSpec
from groundstation.viz.view import FlightView, event_level, event_text
from models.flightlog import FlightLog, read_flight_log

SOURCE_PREFERENCE = ("mocap", "replay", "plant")
"""Which state source a replay draws when a vehicle has several (first present wins)."""


def _vehicles(log: FlightLog) -> tuple[str, ...]:
    named = list(log.meta.get("vehicles", {}))
    return tuple(named + [v for v in log.vehicles() if v not in named])


def _source(log: FlightLog, vehicle: str, wanted: str | None) -> str | None:
    found = log.sources(vehicle)
    if wanted is not None:
        return wanted if wanted in found else None
    for source in SOURCE_PREFERENCE:
        if source in found:
            return source
    return found[0] if found else None


def _z_error(t_state: np.ndarray, z: np.ndarray, t_ref: np.ndarray, z_ref: np.ndarray):
    """z - z_ref at the state times inside the reference's time span (z_ref interpolated)."""
    if t_ref.size == 0:
        return np.zeros(0), np.zeros(0)
    keep = (t_state >= t_ref[0]) & (t_state <= t_ref[-1])
    return t_state[keep], z[keep] - np.interp(t_state[keep], t_ref, z_ref)


def _status_changes(t: np.ndarray, status: np.ndarray, initial: str = "ok"):
    """(t, before, after) of every change of command status."""
    before = np.concatenate([[initial], status[:-1]]) if status.size else status
    changed = np.flatnonzero(status != before)
    return [(float(t[i]), str(before[i]), str(status[i])) for i in changed]


def scene_for_log(log: FlightLog, config: Any | None = None) -> SceneSpec:
    """The log's vehicles, with the separation and geofence of a FlightConfig if given, else
    those of the log's meta.json (keys ``separation_m``, ``geofence_m``), else defaults."""
    vehicles = _vehicles(log)
    if not vehicles:
        raise ValueError(f"{log.directory}: the flight log has no vehicles")
    if config is None:
        return SceneSpec.from_log_meta(log.meta, vehicles)
    return dataclasses.replace(SceneSpec.from_config(config), vehicles=vehicles)


def log_flight(view: FlightView, log: FlightLog, source: str | None = None) -> None:
    """Log every stream of ``log`` into ``view`` (states from ``source``, or the preferred)."""
    for vehicle in view.scene.vehicles:
        t_ref, ref = log.references(vehicle)
        view.log_reference_columns(vehicle, t_ref, ref[:, 0:3])
        chosen = _source(log, vehicle, source)
        if chosen is not None:
            t, x = log.states(vehicle, source=chosen)
            view.log_state_columns(vehicle, t, x)
            view.log_series_columns(paths.Z_ERROR, vehicle, *_z_error(t, x[:, 2], t_ref, ref[:, 2]))
        t_u, u = log.commands(vehicle)
        view.log_series_columns(paths.THRUST, vehicle, t_u, u[:, 0])
        for t_s, before, after in _status_changes(t_u, log.command_status(vehicle)):
            text = event_text("viewer", f"command_{after}", vehicle, f"{before} -> {after}")
            view.log_text(t_s, text, event_level(f"command_{after}"))
    timing = log.tables["timing"]
    for key in sorted(set(timing["vehicle"].tolist())):
        rows = log.timing(key)
        name = key or "process"
        view.log_series_columns(paths.SOLVE, name, rows["t_s"], rows["solve_ms"])
        view.log_series_columns(paths.LATE_TICKS, name, rows["t_s"], rows["late_ticks"])
        measured = ~np.isnan(rows["mocap_to_command_ms"])
        view.log_series_columns(
            paths.LATENCY, name, rows["t_s"][measured], rows["mocap_to_command_ms"][measured]
        )
    for e in log.events():
        view.log_text(e.t_s, event_text(e.source, e.kind, e.vehicle, e.detail), event_level(e.kind))


def replay_to_rrd(
    log_dir: str | Path,
    out_path: str | Path | None = None,
    *,
    recording_id: str | None = None,
    source: str | None = None,
    scene: SceneSpec | None = None,
    config: Any | None = None,
) -> Path:
    """Write the recording of the flight log in ``log_dir`` to ``out_path`` and return it.

    ``out_path`` defaults to ``<log_dir>/replay.rrd``; ``recording_id`` to
    ``replay-<flight_id>``; ``scene`` (which vehicles are drawn, and how) to
    :func:`scene_for_log` of the log and ``config`` (a FlightConfig, optional).
    """
    log = read_flight_log(log_dir)
    out = Path(out_path) if out_path is not None else Path(log_dir) / "replay.rrd"
    scene = scene or scene_for_log(log, config)
    rid = recording_id or f"replay-{log.meta.get('flight_id', Path(log_dir).name)}"
    view = FlightView.open(scene, rid, "save", out)
    try:
        log_flight(view, log, source)
    finally:
        view.close()
    return out
