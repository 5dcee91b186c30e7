"""Scenario and campaign files: the shipped ones describe the paper's study, and every bad
file is one ConfigError naming the file and the key; what a study names (scenarios, roles,
controllers) is checked per case, so a bad case does not stop the others."""

import dataclasses
from pathlib import Path

import pytest

from groundstation.campaign import expand, load_campaign, load_scenario
from groundstation.campaign.campaigns import flight_config
from groundstation.control.settings import VARIANTS
from models.schema import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "config" / "scenarios"
CAMPAIGNS = ROOT / "config" / "campaigns"

SCENARIO = """schema_version = 1
base = "{base}"

[formation]
name = "test stack"

[formation.slots]
cf1 = [0.0, 0.0, 0.2]
cf2 = [0.0, 0.0, 0.0]
cf3 = [0.0, 0.0, -0.3]
"""


def scenario_text():
    return SCENARIO.format(base=ROOT / "config" / "tight_istack.toml")


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "name, formation, z1, z2, r",
    [
        ("vstack_z2_0.4", "V-stack", 0.2, 0.4, 0.1),
        ("vstack_z2_0.3", "V-stack", 0.2, 0.3, 0.1),
        ("istack_z2_0.4", "I-stack", 0.2, 0.4, 0.0),
        ("istack_z2_0.3", "I-stack", 0.2, 0.3, 0.0),
        ("istack_tight", "tight I-stack", 0.2, 0.2, 0.0),
    ],
)
def test_shipped_scenarios_are_the_papers_formations(name, formation, z1, z2, r):
    s = load_scenario(SCENARIOS / f"{name}.toml")
    assert s.name == name and s.config.formation.name == formation
    assert s.roles == {"top": "cf1", "centre": "cf2", "bottom": "cf3"}
    g = s.geometry
    assert (g.z1_m, g.z2_m, g.r_m) == pytest.approx((z1, z2, r))
    slots = s.config.formation.slots
    mid = [(a + b) / 2 for a, b in zip(slots["cf1"][:2], slots["cf2"][:2], strict=True)]
    assert slots["cf3"][:2] == pytest.approx(mid)  # bottom under the middle of the offset
    t = s.config.trajectory
    stacked = t.settle_s + t.traverse_s + t.hold_end_s
    assert 8.0 <= stacked <= 12.0  # the paper's ~10 s flights
    assert t.speed_m_s == 0.4
    assert s.config.source == (SCENARIOS / f"{name}.toml").resolve()


def test_pass_under_flies_the_centre_under_a_hovering_top():
    s = load_scenario(SCENARIOS / "pass_under.toml")
    cfg = s.config
    assert s.roles == {"top": "cf1", "centre": "cf2", "bottom": "cf3"}
    assert cfg.end_position("cf1") == cfg.start_position("cf1") == (1.0, 0.0, 1.2)
    assert cfg.start_position("cf2") == (0.0, 0.0, 1.0) and cfg.end_position("cf2")[0] == 2.0
    assert cfg.end_position("cf3")[:2] == cfg.end_position("cf2")[:2]  # stays stacked


def test_scenario_keeps_the_base_radios_and_lays_tables_over(tmp_path):
    s = load_scenario(write(tmp_path, scenario_text()))
    cfg = s.config
    assert cfg.radios["radio_a"].command_rate_hz == 400.0 and cfg.radio_of("cf3") == "radio_c"
    assert cfg.formation.centre_start_m == (0.0, 0.0, 1.0)  # from the base: merged key by key
    assert cfg.formation.name == "test stack"
    assert s.geometry.z2_m == pytest.approx(0.3)


@pytest.mark.parametrize(
    "edit, key",
    [
        (("[formation]", "[formation]\nslotz = 1"), "formation.slotz"),
        (("schema_version = 1", "schema_version = 1\nbse = 'x'"), "bse"),
        (("[formation]", "[trajectory]\nspeed_m_s = -1.0\n\n[formation]"), "trajectory.speed_m_s"),
        (("[formation]", "[plant]\nseed = -3\n\n[formation]"), "plant.seed"),
        (("[formation]", "[vehicles]\n\n[formation]"), "vehicles"),
        (("cf3 = [0.0, 0.0, -0.3]", "cf3 = [0.0, 0.0, 0.15]"), "formation.slots.cf3"),
        (("cf3 = [0.0, 0.0, -0.3]", "cf3 = [0.0, 0.3, 0.0]"), "formation.slots.cf3"),
        (("cf3 = [0.0, 0.0, -0.3]", "cf3 = [0.0, 0.0, -0.3, 1.0]"), "formation.slots.cf3"),
    ],
)
def test_bad_scenario_names_file_and_key(tmp_path, edit, key):
    path = write(tmp_path, scenario_text().replace(*edit))
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert err.value.file == str(path.resolve())
    assert err.value.key == key


def test_scenario_with_missing_base(tmp_path):
    path = write(tmp_path, SCENARIO.format(base="nowhere.toml"))
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert err.value.key == "base" and "not found" in err.value.reason


def test_campaign_override_errors_name_the_campaign_file(tmp_path):
    path = write(tmp_path, scenario_text())
    with pytest.raises(ConfigError) as err:
        load_scenario(path, {"trajectory": {"settle_s": "long"}}, tmp_path / "c.toml")
    assert err.value.file == str(tmp_path / "c.toml") and err.value.key == "trajectory.settle_s"
    s = load_scenario(path, {"trajectory": {"settle_s": 0.25}}, tmp_path / "c.toml")
    assert s.config.trajectory.settle_s == 0.25
    assert s.config.trajectory.takeoff_s == 4.0  # the rest from the base


def test_paper_campaign_is_the_papers_matrix():
    c = load_campaign(CAMPAIGNS / "paper.toml")
    specs = expand(c)
    assert not [s for s in specs if s.error]
    assert len(specs) == (6 * 2 + 6 * 4 + 6 * 1 + 3) * 5
    assert c.seeds == (1, 2, 3, 4, 5)
    by_study = {}
    for s in specs:
        by_study.setdefault(s.study, []).append(s)
    centre = by_study["centre"]
    assert {s.variant for s in centre} == set(VARIANTS)
    assert all(
        dict(s.controllers) == {"top": "l1_mpc", "centre": s.variant, "bottom": "knode_dw_mpc"}
        for s in centre
    )
    assert {s.scenario for s in centre} == {"vstack_z2_0.4", "istack_z2_0.4"}
    bottom = by_study["bottom"]
    assert {s.scenario for s in bottom} == {
        "vstack_z2_0.3",
        "vstack_z2_0.4",
        "istack_z2_0.3",
        "istack_z2_0.4",
    }
    assert all(
        dict(s.controllers)
        == {"top": "l1_knode_dw_mpc", "centre": "l1_knode_dw_mpc", "bottom": s.variant}
        for s in bottom
    )
    tight = [s for s in by_study["tight"] if s.variant == "l1_knode_dw_mpc"]
    assert len(tight) == 5
    assert set(dict(tight[0].controllers).values()) == {"l1_knode_dw_mpc"}
    seeds = {}
    for s in specs:
        seeds.setdefault(s.case, []).append(s.seed)
    assert all(v == [1, 2, 3, 4, 5] for v in seeds.values())
    assert len({s.trial_id for s in specs}) == len(specs)


def test_paper_trials_fly_the_papers_rates_and_controllers():
    c = load_campaign(CAMPAIGNS / "paper.toml")
    spec = next(s for s in expand(c) if s.study == "centre" and s.variant == "dw_mpc")
    scenario, cfg = flight_config(spec)
    rates = {v: cfg.radios[cfg.radio_of(v)].command_rate_hz for v in cfg.vehicle_names}
    assert rates == {"cf1": 400.0, "cf2": 400.0, "cf3": 200.0}
    assert len({cfg.radio_of(v) for v in cfg.vehicle_names}) == 3  # a Crazyradio each
    variants = {v: cfg.controller_for(v).variant for v in cfg.vehicle_names}
    assert variants == {"cf1": "l1_mpc", "cf2": "dw_mpc", "cf3": "knode_dw_mpc"}


def test_smoke_campaign_is_small_and_short():
    c = load_campaign(CAMPAIGNS / "smoke.toml")
    specs = expand(c)
    assert not [s for s in specs if s.error] and len(specs) <= 30
    _, cfg = flight_config(specs[0])
    assert cfg.trajectory.duration_s < 10.0


CAMPAIGN = """schema_version = 1
name = "t"
trials = 2
scenario_dir = "{dir}"

[[studies]]
name = "a"
scenarios = ["istack_z2_0.4", "no_such_scenario"]
vary = "centre"
variants = ["mpc", "l9_mpc"]
fixed = {{ top = "l1_mpc" }}

[[studies]]
name = "b"
scenarios = ["istack_tight"]
vary = "middle7"
variants = ["mpc"]
"""


def test_bad_cases_carry_their_error_and_the_rest_expands(tmp_path):
    path = write(tmp_path, CAMPAIGN.format(dir=SCENARIOS), "c.toml")
    specs = expand(load_campaign(path))
    assert len(specs) == 2 * 2 * 2 + 2
    errors = {(s.study, s.scenario, s.variant): s.error for s in specs}
    assert errors[("a", "istack_z2_0.4", "mpc")] == ""
    assert "unknown controller 'l9_mpc'" in errors[("a", "istack_z2_0.4", "l9_mpc")]
    assert "scenario 'no_such_scenario' not found" in errors[("a", "no_such_scenario", "mpc")]
    assert "role 'middle7' not in scenario istack_tight" in errors[("b", "istack_tight", "mpc")]
    ok = next(s for s in specs if not s.error)
    assert dict(ok.controllers) == {"top": "l1_mpc", "centre": "mpc", "bottom": "l1_knode_dw_mpc"}


@pytest.mark.parametrize(
    "edit, key",
    [
        (('name = "t"', 'name = "t"\ntrails = 3'), "trails"),
        (('name = "t"', 'name = "bad name"'), "name"),
        (("trials = 2", "trials = 0"), "trials"),
        (('name = "b"', 'name = "a"'), "studies[1].name"),
        (('variants = ["mpc"]', "variants = []"), "studies[1].variants"),
        (('vary = "centre"', 'vary = "top"'), "studies[0].fixed.top"),
        (('vary = "centre"', 'vary = "centre"\npaper = "fig9"'), "studies[0].paper"),
        (("trials = 2", 'trials = 2\nflight_logs = "some"'), "flight_logs"),
    ],
)
def test_bad_campaign_file_names_file_and_key(tmp_path, edit, key):
    path = write(tmp_path, CAMPAIGN.format(dir=SCENARIOS).replace(*edit), "c.toml")
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.file == str(path.resolve()) and err.value.key == key


def test_campaign_overrides_are_checked(tmp_path):
    table = '\n[trajectory]\n{}\n\n[[studies]]\nname = "a"'
    unknown = CAMPAIGN.format(dir=SCENARIOS).replace(
        '\n[[studies]]\nname = "a"', table.format("x = 1")
    )
    path = write(tmp_path, unknown, "c.toml")
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.key == "trajectory.x" and "allowed" in err.value.reason
    bad = CAMPAIGN.format(dir=SCENARIOS).replace(
        '\n[[studies]]\nname = "a"', table.format("settle_s = -1.0")
    )
    path = write(tmp_path, bad, "c.toml")
    specs = expand(load_campaign(path))
    flown = [s for s in specs if s.scenario == "istack_z2_0.4"]
    assert flown and all("trajectory.settle_s" in s.error and str(path) in s.error for s in flown)


def test_spec_hash_follows_seed_and_files(tmp_path):
    scen = write(tmp_path, scenario_text(), "mine.toml")
    text = CAMPAIGN.format(dir=tmp_path).replace('"istack_z2_0.4", "no_such_scenario"', '"mine"')
    c = load_campaign(write(tmp_path, text, "c.toml"))
    first = expand(c)
    h = [s.spec_hash for s in first]
    assert len(set(h[:2])) == 2  # seeds differ
    assert [s.spec_hash for s in expand(c)] == h  # stable
    assert dataclasses.replace(first[0], code="other").spec_hash != h[0]
    assert len(first[0].code) == 16
    scen.write_text(scen.read_text().replace("-0.3]", "-0.35]"))
    assert expand(c)[0].spec_hash != h[0]


def _dw_table(c_d: float) -> str:
    from models.downwash_table import DownwashTable, FitProvenance, table_text
    from models.params import DragSet

    prov = FitProvenance(samples=10, interval95={"c_d": (c_d - 0.1, c_d + 0.1)})
    return table_text(DownwashTable(DragSet(c_d, 0.08), None, prov))


def test_a_studys_downwash_table_reaches_the_varied_role_and_its_hash(tmp_path):
    """``downwash_file`` of a study: the varied role's controller flies the table's constants
    (the fixed roles keep theirs), and a refitted table changes the hash, else the campaign
    would reuse a record flown with the old one."""
    from groundstation.campaign.campaigns import flight_config

    dw = write(tmp_path, _dw_table(0.9), "dw.toml")
    write(tmp_path, scenario_text(), "mine.toml")
    text = CAMPAIGN.format(dir=tmp_path).replace('"istack_z2_0.4", "no_such_scenario"', '"mine"')
    text = text.replace('vary = "centre"', 'vary = "centre"\ndownwash_file = "dw.toml"', 1)
    assert 'downwash_file = "dw.toml"' in text
    c = load_campaign(write(tmp_path, text, "c.toml"))
    first = expand(c)
    assert not first[0].error, first[0].error
    scenario, config = flight_config(first[0])
    centre, top = scenario.roles["centre"], scenario.roles["top"]
    assert config.controllers[centre].downwash_params().drag.drag_coefficient == 0.9
    assert config.controllers[top].downwash_file is None
    before = first[0].spec_hash  # computed from the files when asked
    assert [s.spec_hash for s in expand(c)] == [s.spec_hash for s in first]
    dw.write_text(_dw_table(1.1))
    assert expand(c)[0].spec_hash != before


def test_a_studys_bad_downwash_table_names_the_campaign_and_key(tmp_path):
    write(tmp_path, "[drag]\ndrag_coefficient = -1.0\n", "dw.toml")
    text = CAMPAIGN.format(dir=SCENARIOS).replace(
        'vary = "centre"', 'vary = "centre"\ndownwash_file = "dw.toml"', 1
    )
    path = write(tmp_path, text, "c.toml")
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.key == "studies[0].downwash_file" and "dw.toml" in err.value.reason
    (tmp_path / "dw.toml").unlink()
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.key == "studies[0].downwash_file" and "not found" in err.value.reason


def test_roles_follow_the_slot_heights_not_the_names(tmp_path):
    text = (
        scenario_text()
        .replace("cf1 = [0.0, 0.0, 0.2]", "cf1 = [0.0, 0.0, -0.3]")
        .replace("cf3 = [0.0, 0.0, -0.3]", "cf3 = [0.0, 0.1, 0.2]")
    )
    s = load_scenario(write(tmp_path, text))
    assert s.roles == {"top": "cf3", "centre": "cf2", "bottom": "cf1"}
    assert s.role_of("cf1") == "bottom"
    assert (s.geometry.z1_m, s.geometry.z2_m, s.geometry.r_m) == pytest.approx((0.2, 0.3, 0.1))
