"""Run a campaign on any ``concurrent.futures.Executor``, resumably.

``run_campaign(campaign, out_dir)`` flies every trial of a campaign in the in-process simulator
(groundstation.sim) and writes, under ``out_dir``:

- ``records/<trial_id>.json``: one record per trial, written atomically as the trial finishes
  (groundstation.campaign.records). A later run skips every trial whose record is ``ok`` and
  was made from the same files, controllers and seed; failed trials are run again.
- ``logs/<trial_id>/``: the trial's flight log (models.flightlog), as the campaign's
  ``flight_logs`` says.
- ``runs.json``: one entry per invocation (wall time, trials flown, simulated seconds).
- the summary (trials.csv, trials.json, summary.json, summary.md, figures/): report.py.

Parallelism is the executor's: by default a ``ProcessPoolExecutor`` over the machine's cores.
Any other ``concurrent.futures.Executor`` works, e.g. a dask.distributed cluster's::

    from dask.distributed import Client
    client = Client("tcp://scheduler:8786")          # or Client(LocalCluster(...))
    run_campaign("config/campaigns/paper.toml", "runs/paper", executor=client.get_executor())

The workers need this project installed, and ``out_dir`` must be a path they can write (a
shared file system when they are on other machines): they write the flight logs; the caller
writes the records. An executor passed in is not shut down.

A trial that raises becomes an ``error`` record with its message and the rest runs. When a
worker process dies (the default pool breaks), the trials it took down are run again in a
fresh pool, and after a second break each alone, so only the trial that kills its worker is
recorded as crashed.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from groundstation.campaign import records
from groundstation.campaign.campaigns import (
    Campaign,
    TrialSpec,
    expand,
    flight_config,
    load_campaign,
)
from groundstation.campaign.records import TrialRecord


@dataclass(frozen=True)
class CampaignResult:
    """What a run of a campaign produced. ``wall_s`` and ``sim_s`` count this invocation only
    (trials flown now); ``records`` are all of the campaign's, in file order."""

    campaign: Campaign
    out_dir: Path
    records: list[TrialRecord]
    flown: int
    skipped: int
    wall_s: float
    sim_s: float
    workers: int
    code: str = ""  # fingerprint of the flight code (campaigns.code_fingerprint)

    @property
    def failed(self) -> list[TrialRecord]:
        return [r for r in self.records if not r.ok]


def run_trial(spec: TrialSpec, out_dir: str | Path) -> TrialRecord:
    """Fly one trial (runs in a worker). A trial's own failure is returned as an error
    record, never raised."""
    from groundstation.sim import simulate

    started = time.perf_counter()
    if spec.error:
        return records.from_error(spec, spec.error)
    try:
        scenario, config = flight_config(spec)
        log_rel = f"logs/{spec.trial_id}" if spec.keep_log else ""
        log_dir = Path(out_dir) / log_rel if log_rel else None
        if log_dir is not None and log_dir.exists():
            shutil.rmtree(log_dir)  # a partial log of an interrupted run
        result = simulate(config, seed=spec.seed, log_dir=log_dir)
        return records.from_result(spec, scenario, result, time.perf_counter() - started, log_rel)
    except Exception as exc:
        return records.from_error(spec, describe(exc), time.perf_counter() - started)


def describe(exc: BaseException) -> str:
    """One line for a trial's error: kind, message and where it was raised."""
    from groundstation.config import ConfigError, format_error
    from groundstation.errors import SetupError

    if isinstance(exc, ConfigError):
        return format_error(exc)
    if isinstance(exc, SetupError):
        return f"setup error: {exc}"
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def default_executor(workers: int | None = None) -> ProcessPoolExecutor:
    """Worker processes started fresh (spawn: no state forked from the caller)."""
    return ProcessPoolExecutor(
        max_workers=workers or os.cpu_count() or 1,
        mp_context=multiprocessing.get_context("spawn"),
    )


def run_campaign(
    campaign: Campaign | str | Path,
    out_dir: str | Path,
    executor: Executor | None = None,
    *,
    workers: int | None = None,
    progress: bool = True,
    fresh: bool = False,
    trial_fn: Callable[[TrialSpec, str], TrialRecord] = run_trial,
) -> CampaignResult:
    """Run every trial not yet recorded, then write the summary (report.write_outputs).

    ``executor``: where trials run (default: ``default_executor(workers)``); ``fresh``:
    ignore existing records; ``trial_fn(spec, out_dir) -> TrialRecord`` must be picklable
    for process executors (tests pass a fake)."""
    from groundstation.campaign import report

    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign)
    out = Path(out_dir).resolve()
    records_dir = out / "records"
    records_dir.mkdir(parents=True, exist_ok=True)
    specs = expand(campaign)
    done: dict[str, TrialRecord] = {}
    todo: list[TrialSpec] = []
    for spec in specs:
        path = records.record_path(records_dir, spec.trial_id)
        old = None if fresh else records.read_record(path)
        if old is not None and old.ok and old.spec_hash == spec.spec_hash:
            done[spec.trial_id] = old
        elif spec.error:
            done[spec.trial_id] = records.from_error(spec, spec.error)
            records.write_record(records_dir, done[spec.trial_id])
        else:
            todo.append(spec)
    skipped = len(specs) - len(todo)
    own = executor is None
    n_workers = workers or os.cpu_count() or 1
    started_utc = datetime.now(UTC).isoformat(timespec="seconds")
    wall0 = time.perf_counter()
    bar = _progress(progress, len(specs), skipped)
    flown: list[TrialRecord] = []

    def finished(record: TrialRecord) -> None:
        records.write_record(records_dir, record)
        done[record.trial_id] = record
        flown.append(record)
        if bar is not None:
            sim = sum(r.sim_s for r in flown)
            bar.set_postfix(
                failed=sum(not r.ok for r in done.values()),
                sim_x=f"{sim / max(time.perf_counter() - wall0, 1e-9):.2f}",
            )
            bar.update()

    pool = executor or default_executor(n_workers)
    try:
        broken = _submit_all(pool, todo, out, trial_fn, finished)
        if own and broken:
            pool = _fresh(pool, n_workers)
            broken = _submit_all(pool, broken, out, trial_fn, finished)
            for spec in broken:  # broke twice: each alone, so only the culprit fails
                pool = _fresh(pool, 1)
                if _submit_all(pool, [spec], out, trial_fn, finished):
                    finished(records.from_error(spec, "worker process died in this trial"))
        else:
            for spec in broken:
                finished(records.from_error(spec, "the executor broke during this trial"))
    except BaseException:  # interrupted (Ctrl-C, SIGTERM through the CLI): no trial goes on
        if own:
            _stop_workers(pool)
        raise
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()
    wall_s = time.perf_counter() - wall0
    result = CampaignResult(
        campaign,
        out,
        [done[s.trial_id] for s in specs],
        len(flown),
        skipped,
        wall_s,
        sum(r.sim_s for r in flown),
        n_workers if own else 0,
        specs[0].code if specs else "",
    )
    _log_run(out, started_utc, result, executor)
    report.write_outputs(result)
    return result


def _submit_all(
    pool: Executor,
    specs: Iterable[TrialSpec],
    out: Path,
    trial_fn: Callable[[TrialSpec, str], TrialRecord],
    finished: Callable[[TrialRecord], None],
) -> list[TrialSpec]:
    """Run specs on the pool, passing each record to ``finished``; returns the specs whose
    futures failed because the pool broke (a worker process died)."""
    futures: dict[Future, TrialSpec] = {pool.submit(trial_fn, s, str(out)): s for s in specs}
    broken = []
    for fut in as_completed(futures):
        spec = futures[fut]
        try:
            finished(fut.result())
        except BrokenProcessPool:
            broken.append(spec)
        except Exception as exc:  # the executor could not run the trial (pickling, transport)
            finished(records.from_error(spec, f"executor: {describe(exc)}"))
    return broken


def _stop_workers(pool: Executor) -> None:
    """End the pool's worker processes now (their trials are lost; records written stay)."""
    stop = getattr(pool, "terminate_workers", None)  # Python 3.14
    if stop is not None:
        stop()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.join(timeout=5.0)


def _fresh(pool: Executor, workers: int) -> ProcessPoolExecutor:
    pool.shutdown(wait=True)
    return default_executor(workers)


def _progress(enabled: bool, total: int, initial: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="trial", dynamic_ncols=True, smoothing=0.1)


def _log_run(out: Path, started_utc: str, result: CampaignResult, executor) -> None:
    import json

    path = out / "runs.json"
    try:
        runs = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        runs = []
    runs.append(
        {
            "started_utc": started_utc,
            "wall_s": result.wall_s,
            "trials_flown": result.flown,
            "trials_skipped": result.skipped,
            "sim_s": result.sim_s,
            "workers": result.workers,
            "executor": "ProcessPoolExecutor" if executor is None else type(executor).__name__,
            "code": result.code,
        }
    )
    records.write_json_atomic(path, runs)
