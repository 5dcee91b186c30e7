"""The campaign runner without the simulator: a fake trial stands in for a flight, so the
runner's own behaviour is tested fast: one atomic record per trial, resuming, bad cases and
crashing trials reported while the rest runs, the summary files."""

import csv
import json
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from groundstation.campaign import records, run_campaign, run_trial
from groundstation.campaign.campaigns import expand, load_campaign
from groundstation.campaign.records import TrialRecord, VehicleMetrics

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "config" / "scenarios"
BASE_RMSE = {
    "mpc": 0.08,
    "dw_mpc": 0.05,
    "knode_dw_mpc": 0.04,
    "l1_mpc": 0.03,
    "l1_dw_mpc": 0.025,
    "l1_knode_dw_mpc": 0.02,
}

CAMPAIGN = """schema_version = 1
name = "fake"
trials = 2
scenario_dir = "{dir}"
flight_logs = "none"

[[studies]]
name = "centre"
paper = "centre"
scenarios = ["vstack_z2_0.4", "istack_z2_0.4"]
vary = "centre"
variants = ["dw_mpc", "l1_knode_dw_mpc"]
fixed = {{ top = "l1_mpc", bottom = "knode_dw_mpc" }}
"""


def fake_trial(spec, out_dir):
    """A trial without a flight: metrics from the controllers and the seed; logs its call."""
    if spec.error:
        return records.from_error(spec, spec.error)
    with open(Path(out_dir) / "calls.txt", "a") as fh:
        fh.write(spec.trial_id + "\n")
    vehicles = {}
    for i, (role, variant) in enumerate(spec.controllers):
        rmse = BASE_RMSE[variant] * (1.0 + 0.1 * spec.seed)
        vehicles[f"cf{i + 1}"] = VehicleMetrics(
            vehicle=f"cf{i + 1}",
            role=role,
            variant=variant,
            rate_hz=400.0,
            rmse_m=rmse,
            z_max_m=2.0 * rmse,
            min_separation_m=0.2,
            separation_m={"cfx": 0.2},
            collided=variant == "mpc",
            solve_median_ms=0.4,
            solve_p99_ms=0.9,
            solve_max_ms=1.5,
            late_ticks=1,
            ticks=100,
            statuses={"ok": 100},
            segments={"join": {"rmse_m": rmse, "z_max_m": rmse}},
        )
    return TrialRecord(
        trial_id=spec.trial_id,
        study=spec.study,
        scenario=spec.scenario,
        variant=spec.variant,
        seed=spec.seed,
        status="ok",
        controllers=dict(spec.controllers),
        spec_hash=spec.spec_hash,
        formation="I-stack" if "istack" in spec.scenario else "V-stack",
        geometry={"z1_m": 0.2, "z2_m": 0.4, "r_m": 0.0},
        vehicles=vehicles,
        sim_s=10.0,
        wall_s=0.5,
    )


def raising_trial(spec, out_dir):
    if spec.variant == "dw_mpc" and spec.seed == 2:
        raise RuntimeError("boom")
    return fake_trial(spec, out_dir)


def dying_trial(spec, out_dir):
    """Kills its worker process for one trial (a segfault stands in)."""
    if spec.variant == "dw_mpc" and spec.seed == 1 and "vstack" in spec.scenario:
        os._exit(3)
    return fake_trial(spec, out_dir)


def campaign_file(tmp_path, text=CAMPAIGN):
    path = tmp_path / "c.toml"
    path.write_text(text.format(dir=SCENARIOS))
    return path


def calls(out):
    path = Path(out) / "calls.txt"
    return path.read_text().split() if path.exists() else []


def run(path, out, fn=fake_trial, **kw):
    with ThreadPoolExecutor(2) as pool:
        return run_campaign(path, out, pool, progress=False, trial_fn=fn, **kw)


def test_every_trial_gets_one_record_and_the_summary_is_written(tmp_path):
    out = tmp_path / "out"
    result = run(campaign_file(tmp_path), out)
    assert result.flown == 8 and result.skipped == 0 and not result.failed
    files = sorted(p.name for p in (out / "records").iterdir())
    assert files == sorted(f"{r.trial_id}.json" for r in result.records)
    assert not [p for p in (out / "records").iterdir() if p.name.startswith(".")]  # no temp
    back = records.read_record(out / "records" / files[0])
    assert back == next(r for r in result.records if f"{r.trial_id}.json" == files[0])
    for name in ("trials.csv", "trials.json", "summary.json", "summary.md", "runs.json"):
        assert (out / name).is_file()
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert len(rows) == 8 * 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] == 8 and summary["errors"] == []
    centre = [
        a
        for a in summary["aggregates"]
        if a["role"] == "centre" and a["variant"] == "l1_knode_dw_mpc"
    ]
    assert len(centre) == 2
    seeds_rmse = [0.02 * 1.1, 0.02 * 1.2]
    assert centre[0]["mean"]["rmse_m"] == pytest.approx(sum(seeds_rmse) / 2)
    assert centre[0]["std"]["rmse_m"] == pytest.approx(abs(seeds_rmse[1] - seeds_rmse[0]) / 2**0.5)
    imp = {(i["better"], i["baseline"]): i["ours"] for i in summary["improvements"]}
    assert imp[("l1_knode_dw_mpc", "knode_dw_mpc")] == [None, None]  # no KNODE-DW case here
    assert (out / "figures" / "centre.png").stat().st_size > 1000


def test_a_second_run_resumes_and_flies_nothing(tmp_path):
    out, path = tmp_path / "out", campaign_file(tmp_path)
    first = run(path, out)
    assert len(calls(out)) == 8
    again = run(path, out)
    assert again.flown == 0 and again.skipped == 8 and len(calls(out)) == 8
    assert again.records == first.records
    gone = first.records[3].trial_id
    records.record_path(out / "records", gone).unlink()
    third = run(path, out)
    assert third.flown == 1 and calls(out)[-1] == gone
    assert len(json.loads((out / "runs.json").read_text())) == 3
    fresh = run(path, out, fresh=True)
    assert fresh.flown == 8


def test_a_changed_scenario_or_a_broken_record_is_run_again(tmp_path):
    out, path = tmp_path / "out", campaign_file(tmp_path)
    first = run(path, out)
    broken = records.record_path(out / "records", first.records[0].trial_id)
    broken.write_text('{"trial_id": ')  # a torn file (not written by the runner)
    assert run(path, out).flown == 1
    scen = tmp_path / "mine.toml"
    scen.write_text(
        (SCENARIOS / "istack_z2_0.4.toml").read_text().replace('"../', f'"{ROOT}/config/')
    )
    text = CAMPAIGN.replace('["vstack_z2_0.4", "istack_z2_0.4"]', f'["{scen}"]')
    path2 = tmp_path / "c2.toml"
    path2.write_text(text.format(dir=SCENARIOS))
    assert run(path2, out / "2").flown == 4
    scen.write_text(scen.read_text().replace("cf3 = [0.0, 0.0, -0.4]", "cf3 = [0.0, 0.0, -0.45]"))
    assert run(path2, out / "2").flown == 4


def test_bad_cases_are_reported_and_the_rest_runs(tmp_path):
    text = CAMPAIGN.replace('"istack_z2_0.4"]', '"istack_z2_0.4", "nowhere"]').replace(
        '"l1_knode_dw_mpc"]', '"l1_knode_dw_mpc", "super_mpc"]'
    )
    out = tmp_path / "out"
    result = run(campaign_file(tmp_path, text), out)
    assert len(result.records) == 3 * 3 * 2
    errors = {r.trial_id: r.error for r in result.failed}
    assert len(errors) == 3 * 2 + 2 * 2  # every "nowhere" trial, and super_mpc elsewhere
    assert all("not found" in e for t, e in errors.items() if "nowhere" in t)
    assert all(
        "unknown controller 'super_mpc'" in e for t, e in errors.items() if "nowhere" not in t
    )
    assert len(calls(out)) == 8  # the good trials all flew
    summary = json.loads((out / "summary.json").read_text())
    assert {e["trial_id"] for e in summary["errors"]} == set(errors)
    md = (out / "summary.md").read_text()
    assert "unknown controller 'super_mpc'" in md and "## Errors" in md


def test_a_trial_that_raises_is_an_error_record_and_the_rest_runs(tmp_path):
    out = tmp_path / "out"
    result = run(campaign_file(tmp_path), out, fn=raising_trial)
    failed = result.failed
    assert len(failed) == 2 and all("RuntimeError: boom" in r.error for r in failed)
    assert result.flown == 8 and len(calls(out)) == 6
    assert len(run(campaign_file(tmp_path), out, fn=fake_trial).records) == 8
    assert not run(campaign_file(tmp_path), out).failed  # failed trials are run again


def test_run_trial_turns_a_crash_in_the_simulator_into_an_error_record(tmp_path, monkeypatch):
    import groundstation.sim

    def explode(*a, **k):
        raise FloatingPointError("solver diverged")

    monkeypatch.setattr(groundstation.sim, "simulate", explode)
    spec = expand(load_campaign(campaign_file(tmp_path)))[0]
    rec = run_trial(spec, str(tmp_path))
    assert rec.status == "error" and "FloatingPointError: solver diverged" in rec.error
    assert "(at test_campaign_runner.py:" in rec.error


def test_run_trial_reports_a_missing_knode_model_as_a_setup_error(tmp_path):
    base = (ROOT / "config" / "tight_istack.toml").read_text()
    missing = 'variant = "l1_knode_dw_mpc"\nknode_model = "no/such/model.npz"'
    (tmp_path / "base.toml").write_text(base.replace('variant = "l1_knode_dw_mpc"', missing))
    scen = (SCENARIOS / "istack_z2_0.4.toml").read_text()
    (tmp_path / "s.toml").write_text(scen.replace('"../tight_istack.toml"', '"base.toml"'))
    text = CAMPAIGN.replace('["vstack_z2_0.4", "istack_z2_0.4"]', f'["{tmp_path / "s.toml"}"]')
    spec = expand(load_campaign(campaign_file(tmp_path, text)))[0]
    rec = run_trial(spec, str(tmp_path))
    assert rec.status == "error" and rec.error.startswith("setup error: ")
    assert "needs a KNODE-DW model" in rec.error


@pytest.mark.slow
def test_a_worker_that_dies_fails_only_its_trial(tmp_path):
    """The default process pool breaks; the runner finds the culprit and runs the rest."""
    out = tmp_path / "out"
    result = run_campaign(
        campaign_file(tmp_path), out, workers=2, progress=False, trial_fn=dying_trial
    )
    failed = {r.trial_id: r.error for r in result.failed}
    assert failed == {"centre__vstack_z2_0.4__dw_mpc__s1": "worker process died in this trial"}
    assert sum(r.ok for r in result.records) == 7


def sleeping_trial(spec, out_dir):
    """Stands for a long trial: says which worker flies it, then sleeps."""
    import time

    (Path(out_dir) / f"worker-{os.getpid()}").write_text(spec.trial_id)
    time.sleep(60.0)
    return fake_trial(spec, out_dir)


def test_an_interrupted_campaign_ends_its_worker_processes(tmp_path):
    """A SIGTERM (a job scheduler's stop) or Ctrl-C ends the campaign and its workers at
    once: they used to go on flying their queued trials for a minute as orphans."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    script = (
        "import signal, sys\n"
        "from groundstation.campaign.cli import _interrupt\n"
        "from groundstation.campaign import run_campaign\n"
        "from tests.unit.test_campaign_runner import sleeping_trial\n"
        "signal.signal(signal.SIGTERM, _interrupt)\n"
        "try:\n"
        f"    run_campaign({str(campaign_file(tmp_path))!r}, {str(out)!r}, workers=2,\n"
        "                 progress=False, trial_fn=sleeping_trial)\n"
        "except KeyboardInterrupt:\n"
        "    sys.exit(130)\n"
    )
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=root)
    try:
        deadline = time.monotonic() + 60.0
        while len(list(out.glob("worker-*"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = [int(p.name.removeprefix("worker-")) for p in out.glob("worker-*")]
        assert len(workers) == 2
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20.0) == 130
    finally:
        proc.kill()
    deadline = time.monotonic() + 10.0
    alive = workers
    while alive and time.monotonic() < deadline:
        alive = [pid for pid in workers if Path(f"/proc/{pid}").exists()
                 and "Z" not in Path(f"/proc/{pid}/stat").read_text().split()[2]]  # fmt: skip
        time.sleep(0.1)
    assert not alive
