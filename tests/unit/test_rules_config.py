"""Config keys of the supervisor and mocap tables: defaults, and one clear line per bad file."""

from pathlib import Path

import pytest

from groundstation.config import ConfigError, format_error, load_config

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "bad_config" / "safety"

# file -> (key the error must name, words its reason must contain)
BAD_FILES = {
    "separation_below_body": ("supervisor.separation.xy_m", "smaller than a Crazyflie"),
    "action_unknown": ("supervisor.actions.separation", "must be one of"),
    "action_not_configurable": ("supervisor.actions.tumble", "unknown key"),
    "battery_critical_above_warn": ("supervisor.battery.critical_v", "below warn_v"),
    "battery_warn_out_of_range": ("supervisor.battery.warn_v", "<= 4.2"),
    "mocap_rate_band_inverted": ("supervisor.mocap_rate_max_hz", "exceed mocap_rate_min_hz"),
    "mocap_rate_outside_band": ("mocap.rate_hz", "every flight would warn"),
    "future_tolerance_above_stale": ("supervisor.future_tolerance_s", "below mocap_stale_s"),
    "mocap_port_out_of_range": ("mocap.port", "<= 65535"),
    "mocap_port_with_mock": ("mocap.port", "not used by source = 'mock'"),
    "mocap_interface_not_optitrack": ("mocap.interface_ip", "'optitrack' only"),
    "mocap_interface_malformed": ("mocap.interface_ip", "not an IP address"),
    "mocap_gate_unknown_key": ("mocap.gate.max_sped_m_s", "unknown key"),
    "downwash_radius_too_small": ("supervisor.downwash_radius_m", ">= 0.1"),
}


def test_every_bad_file_is_checked():
    assert {p.stem for p in BAD.glob("*.toml")} == set(BAD_FILES)


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_safety_config_names_file_key_and_reason(name):
    key, words = BAD_FILES[name]
    path = BAD / f"{name}.toml"
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = format_error(info.value)
    assert f": {key}: " in message, message
    assert words in info.value.reason, message
    assert str(path) in message and "\n" not in message


def base_text():
    """A bad file with its one fault undone: must load."""
    return (BAD / "mocap_port_with_mock.toml").read_text().replace("port = 22222\n", "")


def test_the_base_of_the_bad_files_loads_with_the_documented_defaults(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text(base_text())
    sup = load_config(path).supervisor
    assert sup.actions.separation == "land_all" and sup.actions.battery_critical == "land"
    assert (sup.battery.warn_v, sup.battery.critical_v) == (3.8, 3.7)
    assert (sup.mocap_rate_min_hz, sup.tilt_max_deg, sup.tumble_s) == (80.0, 60.0, 1.0)


def test_network_connection_options_load(tmp_path):
    text = base_text().replace(
        'source = "mock"',
        'source = "optitrack"\nhostname = "10.0.0.2"\nport = 1510\ninterface_ip = "10.0.0.5"\n'
        "connect_timeout_s = 2.0\n[mocap.gate]\nmax_speed_m_s = 5.0",
    )
    path = tmp_path / "opti.toml"
    path.write_text(text)
    mocap = load_config(path).mocap
    assert (mocap.port, mocap.interface_ip, mocap.connect_timeout_s) == (1510, "10.0.0.5", 2.0)
    assert mocap.gate.max_speed_m_s == 5.0 and mocap.gate.future_s == 0.05


@pytest.mark.parametrize("name", ["tight_istack", "two_stack", "single"])
def test_shipped_configs_keep_their_separation_above_the_physical_floor(name):
    sep = load_config(ROOT / "config" / f"{name}.toml").supervisor.separation
    assert sep.xy_m >= 0.1 and sep.z_m >= 0.1
