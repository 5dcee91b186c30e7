"""A real (tiny) campaign in the closed-loop simulator: on the default process pool and on a
dask.distributed LocalCluster through the same Executor interface, with identical results
(the seed decides the flight), flight logs, the Fig. 4 time history and resuming."""

import json
import math
from pathlib import Path

import pytest

from groundstation.campaign import run_campaign
from models.flightlog import read_flight_log

ROOT = Path(__file__).resolve().parents[2]

# A low, short flight: take-off 2.1 s, 0.2 s stacked, a 0.2 m traverse (1 s), land 2.1 s.
SCENARIO = f"""schema_version = 1
base = "{ROOT / "config" / "tight_istack.toml"}"

[formation]
name = "low I-stack"
centre_start_m = [0.0, 0.0, 0.5]

[formation.slots]
cf1 = [0.0, 0.0, 0.2]
cf2 = [0.0, 0.0, 0.0]
cf3 = [0.0, 0.0, -0.2]

[trajectory]
takeoff_s = 2.1
settle_s = 0.2
traverse_m = [0.2, 0.0, 0.0]
speed_m_s = 0.4
hold_end_s = 0.0
land_s = 2.1
"""

CAMPAIGN = """schema_version = 1
name = "tiny"
trials = 1
first_seed = 3
scenario_dir = "."
flight_logs = "all"

[[studies]]
name = "tight"
paper = "tight"
scenarios = ["low", "missing"]
variants = ["mpc", "l1_knode_dw_mpc"]
time_history = "l1_knode_dw_mpc"
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    d = tmp_path_factory.mktemp("campaign")
    (d / "low.toml").write_text(SCENARIO)
    (d / "c.toml").write_text(CAMPAIGN)
    return d / "c.toml"


@pytest.fixture(scope="module")
def local_run(campaign):
    out = campaign.parent / "local"
    return run_campaign(campaign, out, workers=2, progress=False)


def metrics_of(result):
    return {
        r.trial_id: {n: (v.rmse_m, v.z_max_m, v.min_separation_m) for n, v in r.vehicles.items()}
        for r in result.records
        if r.ok
    }


@pytest.mark.slow
def test_tiny_campaign_on_the_process_pool(local_run):
    result = local_run
    ok = [r for r in result.records if r.ok]
    assert len(ok) == 2 and result.flown == 2
    assert {r.error for r in result.failed} == {
        f"scenario 'missing' not found ({local_run.campaign.path.parent / 'missing.toml'})"
    }
    for r in ok:
        assert r.sim_s == pytest.approx(2.1 + 0.2 + 1.0 + 0.0 + 2.1 + 0.5)
        for v in r.vehicles.values():
            assert math.isfinite(v.rmse_m) and 0.0 < v.rmse_m < 0.15
            assert v.ticks > 0 and v.statuses
            assert v.rate_hz == (200.0 if v.role == "bottom" else 400.0)
        log = read_flight_log(result.out_dir / r.log_dir)
        assert set(log.vehicles()) == {"cf1", "cf2", "cf3"}
        assert log.meta["seed"] == 3
    best = next(r for r in ok if r.variant == "l1_knode_dw_mpc")
    assert {v.variant for v in best.vehicles.values()} == {"l1_knode_dw_mpc"}
    assert (result.out_dir / "figures" / "tight_time_history.png").stat().st_size > 1000
    summary = json.loads((result.out_dir / "summary.json").read_text())
    assert summary["throughput"]["this_run_sim_s"] == pytest.approx(2 * best.sim_s)
    again = run_campaign(local_run.campaign, result.out_dir, workers=2, progress=False)
    assert again.flown == 0 and metrics_of(again) == metrics_of(result)


@pytest.mark.slow
def test_the_same_campaign_on_a_dask_cluster_gives_the_same_numbers(campaign, local_run):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        result = run_campaign(
            campaign, campaign.parent / "dask", executor=client.get_executor(), progress=False
        )
    assert result.flown == 2 and result.workers == 0
    assert metrics_of(result) == metrics_of(local_run)
    runs = json.loads((result.out_dir / "runs.json").read_text())
    assert runs[-1]["executor"] == "ClientExecutor"
