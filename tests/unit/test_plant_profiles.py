"""Named plant profiles and campaigns on them: a campaign selects a plant by name, lays its
own [plant] table over it, and its KNODE variants fly that plant's residual."""

from pathlib import Path

import pytest

from groundstation.campaign import expand, load_campaign
from groundstation.campaign.campaigns import flight_config
from models.plant.profiles import knode_model_path, load_profile, profile_names
from models.plant.settings import PlantSettings
from models.schema import ConfigError, build

ROOT = Path(__file__).resolve().parents[2]

CAMPAIGN = """schema_version = 1
name = "on_a_plant"
trials = 1
scenario_dir = "{scenarios}"
{profile}

[plant.ambient]
force_n = 0.001

[[studies]]
name = "tight"
scenarios = ["istack_tight"]
vary = "centre"
variants = ["l1_knode_dw_mpc", "l1_mpc"]
"""


def campaign_file(tmp_path, profile_line: str) -> Path:
    path = tmp_path / "c.toml"
    scenarios = ROOT / "config" / "scenarios"
    path.write_text(CAMPAIGN.format(scenarios=scenarios, profile=profile_line))
    return path


@pytest.mark.parametrize("name", profile_names())
def test_every_shipped_profile_is_valid_plant_settings(name):
    build(PlantSettings, load_profile(name), f"{name}.toml", "plant")


def test_the_profiles_select_what_they_say():
    hw = build(PlantSettings, load_profile("hardware_like"), "hardware_like.toml")
    assert hw.uncertainty.enabled and hw.rotor_drag.enabled and hw.battery_sag.enabled
    assert hw.imu.enabled and hw.ambient.enabled and hw.downwash.model == "dw"
    wake = build(PlantSettings, load_profile("delayed_wake"), "delayed_wake.toml")
    assert wake.downwash.model == "delayed_wake" and wake.uncertainty.enabled


def test_a_campaign_flies_its_plant_with_its_own_table_over_it(tmp_path):
    campaign = load_campaign(campaign_file(tmp_path, 'plant_profile = "hardware_like"'))
    specs = {s.variant: s for s in expand(campaign)}
    _, config = flight_config(specs["l1_knode_dw_mpc"])
    assert config.plant.rotor_drag.enabled and config.plant.uncertainty.enabled
    assert config.plant.ambient.force_n == 0.001  # the campaign's table over the profile
    residual = str(knode_model_path("hardware_like", 0))
    assert {config.controllers[v].knode_model for v in config.controllers} == {residual}
    none = load_campaign(campaign_file(tmp_path, ""))
    _, plain = flight_config(expand(none)[0])
    assert not plain.plant.rotor_drag.enabled and plain.plant.ambient.force_n == 0.001
    assert all(c.knode_model == "" for c in plain.controllers.values())
    assert expand(none)[0].spec_hash != specs["l1_knode_dw_mpc"].spec_hash


def test_an_unknown_profile_names_the_campaign_file_and_key(tmp_path):
    path = campaign_file(tmp_path, 'plant_profile = "wind_tunnel"')
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.file == str(path) and err.value.key == "plant_profile"
    assert "hardware_like" in err.value.reason
