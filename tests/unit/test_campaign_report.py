"""The paper comparison, the findings checks, the results report and the figures, on
aggregates and flight logs made by hand (no simulator)."""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from groundstation.campaign import findings as fnd
from groundstation.campaign import records, run_campaign
from groundstation.campaign.campaigns import Study
from groundstation.campaign.figures import study_figure, time_history_figure
from groundstation.campaign.records import Aggregate
from groundstation.campaign.results_text import write_results
from models.flightlog import FlightLogWriter, flight_meta
from tests.unit.test_campaign_runner import SCENARIOS, fake_trial

CENTRE = Study(name="c", scenarios=("v", "i"), variants=(), vary="centre", paper="centre")
BOTTOM = Study(name="b", scenarios=(), variants=(), vary="bottom", paper="bottom")
TIGHT = Study(name="t", scenarios=("tight",), variants=(), vary="centre", paper="tight")


def agg(study, scenario, variant, role, rmse, zmax=None, std=0.001, collided=0, z2=0.4, **kw):
    zmax = 2 * rmse if zmax is None else zmax
    formation = kw.get("formation", "I-stack" if scenario.startswith("i") else "V-stack")
    return Aggregate(
        study=study,
        scenario=scenario,
        variant=variant,
        role=role,
        vehicle={"top": "cf1", "centre": "cf2", "bottom": "cf3"}[role],
        controller=kw.get("controller", variant),
        formation=formation,
        geometry={"z1_m": 0.2, "z2_m": z2, "r_m": 0.0},
        trials=5,
        ok=5,
        collided=collided,
        mean={"rmse_m": rmse, "z_max_m": zmax},
        std={"rmse_m": std, "z_max_m": std},
        min_separation_m=0.15,
        solve_median_ms=0.4,
        solve_p99_ms=1.0,
        late_ticks=0,
    )


def centre_study(**worse):
    """Centre vehicle: each L1 variant better than its base, L1 KNODE-DW best."""
    rmse = {"mpc": 0.10, "dw_mpc": 0.06, "knode_dw_mpc": 0.04, "l1_mpc": 0.03}
    rmse |= {"l1_dw_mpc": 0.025, "l1_knode_dw_mpc": 0.02} | worse
    return [
        agg("c", s, v, "centre", r * (1.0 if s == "v" else 2.0), collided=int(v == "mpc"))
        for s in ("v", "i")
        for v, r in rmse.items()
    ]


def test_relative_improvements_average_over_scenarios():
    imp = {(i.study, i.better): i for i in fnd.improvements(centre_study(), [CENTRE])}
    l1k = imp[("centre", "l1_knode_dw_mpc")]
    assert l1k.ours == pytest.approx((50.0, 50.0))
    assert l1k.paper == (47.9, 40.4)
    assert l1k.per_scenario["v"] == pytest.approx((50.0, 50.0))
    assert imp[("centre", "l1_mpc")].ours == pytest.approx((25.0, 25.0))
    assert fnd.relative(0.03, 0.0) != fnd.relative(0.03, 0.0)  # nan, not a division error


def findings_of(aggs, studies):
    return {f.claim: f for f in fnd.findings(aggs, studies)}


def test_centre_findings_hold_when_the_numbers_say_so():
    got = findings_of(centre_study(), [CENTRE])
    best = got["L1 KNODE-DW MPC is the best controller for the centre vehicle"]
    assert best.holds is True
    l1 = next(f for c, f in got.items() if c.startswith("Adding L1 improves"))
    assert l1.holds is True and "12 of 12" in l1.evidence
    collided = got["Nominal MPC on the centre vehicle collides with the bottom vehicle"]
    assert collided.holds is True and "2 of 10" in collided.evidence


def test_centre_findings_fail_with_the_exception_named():
    got = findings_of(centre_study(l1_dw_mpc=0.07), [CENTRE])
    l1 = next(f for c, f in got.items() if c.startswith("Adding L1 improves"))
    assert l1.holds is False and "l1_dw_mpc vs dw_mpc in v" in l1.evidence
    ladder = next(f for c, f in got.items() if c.startswith("On average"))
    assert ladder.holds is False


def test_findings_without_data_are_not_checked():
    got = findings_of([agg("c", "v", "l1_mpc", "centre", 0.02)], [CENTRE])
    l1 = next(f for c, f in got.items() if c.startswith("Adding L1 improves"))
    assert l1.holds is None
    assert not any("Nominal MPC" in c for c in got)


def bottom_study(narrow_factor):
    """Bottom vehicle at z2 0.4 (all match) and 0.3 (only L1 KNODE-DW keeps its RMSE)."""
    rmse = {"mpc": 0.08, "knode_dw_mpc": 0.021, "l1_dw_mpc": 0.0205, "l1_mpc": 0.0215}
    rmse["l1_knode_dw_mpc"] = 0.02
    out = []
    for s, z2 in (("i4", 0.4), ("i3", 0.3)):
        for v, r in rmse.items():
            keep = v == "l1_knode_dw_mpc" or z2 == 0.4
            out.append(agg("b", s, v, "bottom", r * (1.0 if keep else narrow_factor), z2=z2))
    return out


def test_bottom_findings():
    got = findings_of(bottom_study(1.5), [BOTTOM])
    match = next(f for c, f in got.items() if c.startswith("At z2 = 0.4 m"))
    assert match.holds is True
    keep = next(f for c, f in got.items() if c.startswith("At z2 = 0.3 m"))
    assert keep.holds is True and "l1_knode_dw_mpc: RMSE x1.00 (kept)" in keep.evidence
    nominal = next(f for c, f in got.items() if "over nominal MPC" in c)
    assert nominal.holds is True
    same = findings_of(bottom_study(1.0), [BOTTOM])
    assert next(f for c, f in same.items() if c.startswith("At z2 = 0.3 m")).holds is False


def test_bottom_beats_centre_compares_the_same_scenario_and_controller():
    centre = [agg("c", "i4", v, "centre", 0.05) for v in ("l1_mpc", "knode_dw_mpc")]
    bottom = [agg("b", "i4", v, "bottom", r) for v, r in (("l1_mpc", 0.03), ("knode_dw_mpc", 0.06))]
    got = findings_of(centre + bottom, [CENTRE, BOTTOM])
    f = next(f for c, f in got.items() if c.startswith("Every controller tracks better"))
    assert f.holds is False and "knode_dw_mpc in i4: bottom 0.060 vs centre 0.050" in f.evidence


def test_tight_findings():
    roles = [
        agg("t", "tight", "l1_knode_dw_mpc", r, x, controller="l1_knode_dw_mpc")
        for r, x in (("top", 0.03), ("centre", 0.06), ("bottom", 0.05))
    ]
    others = [agg("t", "tight", "mpc", "centre", 0.2, collided=4)]
    got = findings_of(roles + others, [TIGHT])
    assert got[
        "The centre vehicle has the largest RMSE and z_max of the three in the tight I-stack"
    ].holds
    assert next(f for c, f in got.items() if "without collision" in c).holds is True
    assert next(f for c, f in got.items() if "typically collide" in c).holds is True


def test_transient_finding_compares_the_traverse_segment():
    study = Study(name="p", scenarios=("pu",), variants=(), vary="centre", paper="transient")
    rows = []
    for v, z in (("l1_mpc", 0.05), ("l1_knode_dw_mpc", 0.03)):
        a = agg("p", "pu", v, "centre", 0.01)
        a.mean.update({"traverse.rmse_m": z / 2, "traverse.z_max_m": z})
        a.std.update({"traverse.rmse_m": 0.0, "traverse.z_max_m": 0.0})
        rows.append(a)
    f = next(f for c, f in findings_of(rows, [study]).items() if c.startswith("Entering"))
    assert f.holds is True and "traverse.z_max_m: L1 KNODE-DW 0.030 vs L1 0.050 m" in f.evidence


PAPERISH = """schema_version = 1
name = "mini"
trials = 2
scenario_dir = "{dir}"
flight_logs = "none"

[[studies]]
name = "centre"
paper = "centre"
scenarios = ["vstack_z2_0.4", "istack_z2_0.4"]
vary = "centre"
variants = ["knode_dw_mpc", "l1_mpc", "l1_knode_dw_mpc"]
fixed = {{ top = "l1_mpc", bottom = "knode_dw_mpc" }}

[[studies]]
name = "tight"
paper = "tight"
scenarios = ["istack_tight"]
variants = ["l1_knode_dw_mpc"]
"""


def test_results_report_sets_our_numbers_beside_the_papers(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(PAPERISH.format(dir=SCENARIOS))
    with ThreadPoolExecutor(2) as pool:
        result = run_campaign(path, tmp_path / "out", pool, progress=False, trial_fn=fake_trial)
    report = tmp_path / "docs" / "results.md"
    write_results(result, report)
    text = report.read_text()
    assert "small campaign (`mini`, 2 trial(s) per case), not the paper's full matrix" in text
    assert "| centre | L1 KNODE-DW MPC vs KNODE-DW MPC | 50.0 % | 47.9 % |" in text
    assert "| centre | L1 MPC vs KNODE-DW MPC | 25.0 % | 28.5 % |" in text
    assert "| centre | 0.023 ± 0.001 | 0.057 |" in text  # 0.02 x (1.1, 1.2) for seeds 1, 2
    assert "![centre](figures/campaign_centre.png)" in text
    assert (tmp_path / "docs" / "figures" / "campaign_centre.png").is_file()
    assert "| vstack_z2_0.4 | V-stack | 0.20 / 0.40 / 0.10 |" in text
    mine = text.replace(fnd_placeholder(text), "The lead's reading.\n")
    report.write_text(mine)
    write_results(result, report)
    assert "The lead's reading.\n" in report.read_text()
    other = tmp_path / "docs" / "results_other.md"  # a sibling report (another plant)
    (tmp_path / "docs" / "figures" / "campaign_centre.png").write_bytes(b"the paper's")
    write_results(result, other)
    assert "![centre](figures/results_other_centre.png)" in other.read_text()
    assert (tmp_path / "docs" / "figures" / "results_other_centre.png").is_file()
    assert (tmp_path / "docs" / "figures" / "campaign_centre.png").read_bytes() == b"the paper's"
    assert "results_other.md` on" in other.read_text()  # the header names this report


def test_every_figure_title_names_the_plant(tmp_path, monkeypatch):
    """Sibling reports (the same studies on other plants) draw figures that look alike."""
    from dataclasses import replace

    from groundstation.campaign import figures

    path = tmp_path / "c.toml"
    path.write_text(PAPERISH.format(dir=SCENARIOS))
    with ThreadPoolExecutor(2) as pool:
        result = run_campaign(path, tmp_path / "out", pool, progress=False, trial_fn=fake_trial)
    titles = []
    monkeypatch.setattr(figures, "study_figure", lambda rows, v, title, *a: titles.append(title))
    aggs = records.aggregate(result.records)
    figures.campaign_figures(result, aggs, tmp_path / "figs")
    other = replace(result, campaign=replace(result.campaign, plant_profile="delayed_wake"))
    figures.campaign_figures(other, aggs, tmp_path / "figs")
    assert titles == [
        "centre; plant: truth",
        "centre; plant: delayed_wake",
    ]


def fnd_placeholder(text):
    start = text.index("<!-- interpretation:begin -->\n") + len("<!-- interpretation:begin -->\n")
    return text[start : text.index("<!-- interpretation:end -->")]


def test_figures_are_written(tmp_path):
    rows = centre_study()
    variants = ["mpc", "dw_mpc", "knode_dw_mpc", "l1_mpc", "l1_dw_mpc", "l1_knode_dw_mpc"]
    png = study_figure(rows, variants, "centre", "centre", tmp_path / "f" / "c.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
    log_dir = tmp_path / "log"
    meta = flight_meta("t", {}, {}, {})
    with FlightLogWriter(log_dir, "sim", meta) as w:
        for k, t in enumerate(np.arange(0.0, 1.0, 0.01)):
            for i, name in enumerate(("cf1", "cf2", "cf3")):
                x = np.r_[0.0, 0.0, 1.2 - 0.2 * i + 0.01 * math.sin(k), np.zeros(3), 0, 0, 0, 1]
                w.append_state_vector(t, name, x, source="plant")
                w.append_command(t, name, 0.33 + 0.01 * i, (0.0, 0.0, 0.0))
                w.append_reference(t, name, x[:3], (0.0, 0.0, 0.0))
    roles = {"cf1": "top", "cf2": "centre", "cf3": "bottom"}
    png = time_history_figure(log_dir, roles, "tight", tmp_path / "f" / "t.png")
    assert png.stat().st_size > 1000
