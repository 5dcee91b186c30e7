"""Per-trial records (one JSON file each, written atomically) and their aggregates.

A record holds what a trial is (study, scenario, variant, seed, controllers per role), how it
went (``status`` "ok" or "error" with the error text), per-vehicle metrics, the flight-log path
(relative to the campaign's output directory) and the simulated and wall seconds it took.

Per vehicle: position RMSE and z_max [m] over the formation segment (start of settle to start
of landing, groundstation.metrics), the same per segment (``join``: the second half of take-off,
moving sideways into the slot; ``settle``; ``traverse``; ``hold``; ``leave``: the first half of
landing, moving out of the stack), the minimum distance to each other vehicle over the whole
flight [m], the collision flag, solve-time statistics [ms] and late ticks.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from groundstation import metrics

RECORD_VERSION = 1
METRICS = ("rmse_m", "z_max_m")


@dataclass(frozen=True)
class VehicleMetrics:
    vehicle: str
    role: str
    variant: str
    rate_hz: float
    rmse_m: float
    z_max_m: float
    min_separation_m: float
    separation_m: dict[str, float]
    collided: bool
    solve_median_ms: float
    solve_p99_ms: float
    solve_max_ms: float
    late_ticks: int
    ticks: int
    statuses: dict[str, int]
    segments: dict[str, dict[str, float]]  # segment -> {"rmse_m", "z_max_m"}


@dataclass(frozen=True)
class TrialRecord:
    trial_id: str
    study: str
    scenario: str
    variant: str
    seed: int
    status: str  # "ok" | "error"
    controllers: dict[str, str]  # role -> variant
    spec_hash: str
    formation: str = ""
    geometry: dict[str, float] = field(default_factory=dict)  # z1_m, z2_m, r_m
    vehicles: dict[str, VehicleMetrics] = field(default_factory=dict)
    error: str = ""
    sim_s: float = 0.0
    wall_s: float = 0.0
    log_dir: str = ""
    version: int = RECORD_VERSION

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def by_role(self, role: str) -> VehicleMetrics | None:
        return next((v for v in self.vehicles.values() if v.role == role), None)

    def to_json(self) -> dict[str, Any]:
        return _finite(asdict(self))

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialRecord:
        vehicles = {k: VehicleMetrics(**_nan(v)) for k, v in data.get("vehicles", {}).items()}
        return cls(**{**_nan(data), "vehicles": vehicles})


def segment_windows(phases: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    """The flight segments of one vehicle's phase times [s]."""
    t0, t1 = phases["takeoff"]
    l0, l1 = phases["land"]
    return {
        "join": (0.5 * (t0 + t1), t1),
        "settle": phases["settle"],
        "traverse": phases["traverse"],
        "hold": phases["hold"],
        "leave": (l0, 0.5 * (l0 + l1)),
    }


def from_result(spec, scenario, result, wall_s: float, log_dir: str) -> TrialRecord:
    """The record of a finished trial (``result``: a groundstation.sim.SimResult)."""
    vehicles = {}
    for name, v in result.vehicles.items():
        trace = result.traces[name]
        segments = {}
        for seg, window in segment_windows(result.phase_times[name]).items():
            m = metrics.tracking(trace["t_s"], trace["position_m"], trace["reference_m"], window)
            segments[seg] = {"rmse_m": m.rmse_m, "z_max_m": m.z_max_m}
        seps = {k: float(s) for k, s in v.min_separation_m.items()}
        vehicles[name] = VehicleMetrics(
            vehicle=name,
            role=scenario.role_of(name),
            variant=v.variant,
            rate_hz=v.rate_hz,
            rmse_m=v.tracking.rmse_m,
            z_max_m=v.tracking.z_max_m,
            min_separation_m=min(seps.values()) if seps else math.nan,
            separation_m=seps,
            collided=bool(v.collided),
            solve_median_ms=v.timing.median_ms,
            solve_p99_ms=v.timing.p99_ms,
            solve_max_ms=v.timing.max_ms,
            late_ticks=v.timing.late_ticks,
            ticks=v.timing.ticks,
            statuses=dict(v.timing.statuses),
            segments=segments,
        )
    g = scenario.geometry
    return TrialRecord(
        trial_id=spec.trial_id,
        study=spec.study,
        scenario=spec.scenario,
        variant=spec.variant,
        seed=spec.seed,
        status="ok",
        controllers=dict(spec.controllers),
        spec_hash=spec.spec_hash,
        formation=scenario.config.formation.name,
        geometry={k: round(x, 9) for k, x in (("z1_m", g.z1_m), ("z2_m", g.z2_m), ("r_m", g.r_m))},
        vehicles=vehicles,
        sim_s=float(result.sim_s),
        wall_s=wall_s,
        log_dir=log_dir,
    )


def from_error(spec, error: str, wall_s: float = 0.0) -> TrialRecord:
    """The record of a trial that could not be set up or crashed."""
    return TrialRecord(
        trial_id=spec.trial_id,
        study=spec.study,
        scenario=spec.scenario,
        variant=spec.variant,
        seed=spec.seed,
        status="error",
        controllers=dict(spec.controllers),
        spec_hash=spec.spec_hash,
        error=error,
        wall_s=wall_s,
    )


def record_path(records_dir: Path, trial_id: str) -> Path:
    return Path(records_dir) / f"{trial_id}.json"


def write_record(records_dir: Path, record: TrialRecord) -> Path:
    """Write one record atomically (a reader sees the old file or the whole new one)."""
    path = record_path(records_dir, record.trial_id)
    write_json_atomic(path, record.to_json())
    return path


def write_json_atomic(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(_finite(data), fh, indent=1, allow_nan=False)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_record(path: Path) -> TrialRecord | None:
    """A record file read back, or None when it is missing, unreadable or of another version."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        if data.get("version") != RECORD_VERSION:
            return None
        return TrialRecord.from_json(data)
    except (OSError, ValueError, TypeError, AttributeError):
        return None


@dataclass(frozen=True)
class Aggregate:
    """Mean and sample standard deviation over the ok trials of one case, for one role."""

    study: str
    scenario: str
    variant: str
    role: str
    vehicle: str
    controller: str
    formation: str
    geometry: dict[str, float]
    trials: int
    ok: int
    collided: int
    mean: dict[str, float]
    std: dict[str, float]
    min_separation_m: float
    solve_median_ms: float
    solve_p99_ms: float
    late_ticks: int

    def to_json(self) -> dict[str, Any]:
        return _finite(asdict(self))


def aggregate(records: list[TrialRecord]) -> list[Aggregate]:
    """One Aggregate per (study, scenario, variant, role), in the records' order."""
    groups: dict[tuple[str, str, str], list[TrialRecord]] = {}
    for r in records:
        groups.setdefault((r.study, r.scenario, r.variant), []).append(r)
    out = []
    for (study, scenario, variant), group in groups.items():
        done = [r for r in group if r.ok]
        if not done:
            continue
        for role_metrics in done[0].vehicles.values():
            role = role_metrics.role
            rows = [m for m in (r.by_role(role) for r in done) if m is not None]
            mean, std = {}, {}
            for key, values in _metric_columns(rows).items():
                mean[key], std[key] = _mean_std(values)
            out.append(
                Aggregate(
                    study=study,
                    scenario=scenario,
                    variant=variant,
                    role=role,
                    vehicle=role_metrics.vehicle,
                    controller=role_metrics.variant,
                    formation=done[0].formation,
                    geometry=done[0].geometry,
                    trials=len(group),
                    ok=len(rows),
                    collided=sum(m.collided for m in rows),
                    mean=mean,
                    std=std,
                    min_separation_m=min(m.min_separation_m for m in rows),
                    solve_median_ms=float(np.median([m.solve_median_ms for m in rows])),
                    solve_p99_ms=max(m.solve_p99_ms for m in rows),
                    late_ticks=sum(m.late_ticks for m in rows),
                )
            )
    return out


def _metric_columns(rows: list[VehicleMetrics]) -> dict[str, list[float]]:
    cols: dict[str, list[float]] = {k: [getattr(m, k) for m in rows] for k in METRICS}
    cols["min_separation_m"] = [m.min_separation_m for m in rows]
    for seg in rows[0].segments if rows else ():
        for k in METRICS:
            cols[f"{seg}.{k}"] = [m.segments.get(seg, {}).get(k, math.nan) for m in rows]
    return cols


def _mean_std(values: list[float]) -> tuple[float, float]:
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else 0.0


def _finite(value: Any) -> Any:
    """Strict JSON: NaN and infinities become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _nan(data: dict[str, Any]) -> dict[str, Any]:
    """The inverse of _finite for a record's numbers (null -> nan), tables included."""
    return {
        k: math.nan if v is None else _nan(v) if isinstance(v, dict) else v for k, v in data.items()
    }
