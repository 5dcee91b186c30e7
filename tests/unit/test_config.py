"""Flight setup files: the shipped ones load, look-ups work, and every bad file gets one clear
ConfigError naming the file and the key."""

import dataclasses
from pathlib import Path

import pytest

from groundstation.config import ConfigError, format_error, load_config
from groundstation.control.settings import ControllerSettings

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
BAD = ROOT / "tests" / "data" / "bad_config"


def write(tmp_path, text, name="flight.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def base_text():
    """A valid two-vehicle setup: a bad file with its one fault undone."""
    bad = (BAD / "radio_uri_same.toml").read_text()
    return bad.replace(
        '[vehicles.cf2]\nradio_uri = "mock://cf1"', '[vehicles.cf2]\nradio_uri = "mock://cf2"'
    )


@pytest.mark.parametrize(
    "name", ["tight_istack", "two_stack", "single", "five_istack", "five_vstack"]
)
def test_shipped_configs_load(name):
    cfg = load_config(CONFIG / f"{name}.toml")
    assert cfg.source == (CONFIG / f"{name}.toml").resolve()
    assert set(cfg.controllers) == set(cfg.vehicles)


def test_tight_istack_is_the_papers_setup():
    cfg = load_config(CONFIG / "tight_istack.toml")
    assert cfg.vehicle_names == ("cf1", "cf2", "cf3")
    assert [cfg.start_position(v) for v in cfg.vehicle_names] == [
        (0.0, 0.0, 1.2),
        (0.0, 0.0, 1.0),
        (0.0, 0.0, 0.8),
    ]
    # the paper's rates (top and centre 400 Hz, bottom 200 Hz); through cflib two vehicles at
    # 400 Hz do not fit one Crazyradio (docs/hardware.md), so each has a dongle of its own
    rates = {v: cfg.radios[cfg.radio_of(v)].command_rate_hz for v in cfg.vehicle_names}
    assert rates == {"cf1": 400.0, "cf2": 400.0, "cf3": 200.0}
    assert all(len(r.vehicles) == 1 for r in cfg.radios.values())
    assert {(r.link, r.dongle) for r in cfg.radios.values()} == {("cflib", "fake")}
    assert {c.variant for c in cfg.controllers.values()} == {"l1_knode_dw_mpc"}
    assert cfg.trajectory.traverse_s == pytest.approx(5.0 + 0.5)  # 2 m at 0.4 m/s + ramps
    assert cfg.end_position("cf3") == pytest.approx((2.0, 0.0, 0.8))
    assert cfg.trajectory.duration_s == pytest.approx(4 + 3 + 5.5 + 2 + 4)
    assert cfg.mocap.source == "mock" and cfg.mocap.rate_hz == 120.0
    assert all(r.link == "cflib" and r.dongle == "fake" for r in cfg.radios.values())


def test_lookups_reject_unknown_names():
    cfg = load_config(CONFIG / "two_stack.toml")
    with pytest.raises(KeyError, match="cf9"):
        cfg.controller_for("cf9")
    with pytest.raises(KeyError, match="radio_z"):
        cfg.vehicles_on("radio_z")


def test_vehicle_table_is_merged_over_default(tmp_path):
    text = base_text().replace(
        'variant = "l1_dw_mpc"',
        'variant = "l1_dw_mpc"\nhorizon_steps = 30\n[controllers.default.weights]\n'
        'position = [1.0, 2.0, 3.0]\n\n[controllers.cf2]\nvariant = "mpc"\n'
        "[controllers.cf2.weights]\nthrust = 7.0",
    )
    cfg = load_config(write(tmp_path, text))
    cf1, cf2 = cfg.controller_for("cf1"), cfg.controller_for("cf2")
    assert (cf1.variant, cf2.variant) == ("l1_dw_mpc", "mpc")
    assert cf1.horizon_steps == cf2.horizon_steps == 30
    assert cf2.weights.position == (1.0, 2.0, 3.0) and cf2.weights.thrust == 7.0
    assert cf1.weights.thrust == ControllerSettings().weights.thrust


def test_missing_controllers_table_gives_defaults(tmp_path):
    text = base_text().replace('[controllers.default]\nvariant = "l1_dw_mpc"\n', "")
    cfg = load_config(write(tmp_path, text))
    assert cfg.controller_for("cf1") == ControllerSettings()


def test_traverse_override_moves_only_that_vehicle(tmp_path):
    text = base_text().replace(
        "land_s = 2.0", "land_s = 2.0\n[trajectory.traverse_override]\ncf1 = [0.0, 0.0, 0.0]"
    )
    cfg = load_config(write(tmp_path, text))
    assert cfg.end_position("cf1") == cfg.start_position("cf1") == (0.0, 0.0, 1.15)
    assert cfg.end_position("cf2") == (1.0, 0.0, 0.85)


def test_relative_paths_are_taken_from_the_config_directory(tmp_path):
    (tmp_path / "keys").mkdir()
    for name in ("server.key", "server.key_secret", "client.key", "client.key_secret"):
        (tmp_path / "keys" / name).write_text("x")
    (tmp_path / "flight-0001").mkdir()
    bad = (BAD / "curve_key_missing.toml").read_text()
    text = bad.replace('source = "mock"', 'source = "replay"\nreplay_log = "flight-0001"')
    text += '\n[logging]\ndirectory = "../out"\n[viewer]\nmode = "save"\nrecording_path = "a.rrd"\n'
    cfg = load_config(write(tmp_path, text))
    assert cfg.bus.curve.server_secret_key_file == tmp_path / "keys" / "server.key_secret"
    assert cfg.mocap.replay_log == tmp_path / "flight-0001"
    assert cfg.logging.directory == tmp_path.parent / "out"
    assert cfg.viewer.recording_path == tmp_path / "a.rrd"


def test_hardware_setup_with_real_mocap_loads(tmp_path):
    text = (BAD / "cflib_with_mock_mocap.toml").read_text()
    text = text.replace('source = "mock"', 'source = "vicon"\nhostname = "192.168.1.10"')
    cfg = load_config(write(tmp_path, text))
    assert cfg.vehicles["cf1"].radio_uri == "radio://0/80/2M/E7E7E7E701"
    assert cfg.radios["radio_a"].link == "cflib"


def test_loopback_tcp_needs_no_keys(tmp_path):
    text = base_text().replace('transport = "ipc"', 'transport = "tcp"\nhost = "localhost"')
    assert load_config(write(tmp_path, text)).bus.curve is None


def test_thrust_calibration_maps_newtons_to_counts():
    cal = load_config(CONFIG / "single.toml").vehicles["cf1"].thrust
    assert cal.newtons_to_counts(4 * 0.18) == pytest.approx(65535)
    assert cal.newtons_to_counts(0.0) == 0.0
    bench = dataclasses.replace(cal, command_map="counts_per_newton", counts_per_newton=1e5)
    assert bench.newtons_to_counts(0.3) == pytest.approx(30000)


# file -> (key the error must name, words its reason must contain)
BAD_FILES = {
    "toml_syntax": ("<file>", "not valid TOML"),
    "schema_version_missing": ("schema_version", "missing"),
    "schema_version_wrong": ("schema_version", "is 2"),
    "unknown_table": ("vehicle", "unknown key"),
    "unknown_vehicle_key": ("vehicles.cf1.mass", "unknown key"),
    "mass_wrong_type": ("vehicles.cf1.mass_kg", "must be a number"),
    "mass_out_of_range": ("vehicles.cf1.mass_kg", "<= 1.0"),
    "hover_impossible": ("vehicles.cf1.mass_kg", "hover thrust"),
    "pad_wrong_length": ("vehicles.cf1.pad_m", "3 elements"),
    "pads_same": ("vehicles.cf2.pad_m", "from vehicles.cf1.pad_m"),
    "firmware_missing": ("vehicles.cf2.thrust.firmware", "missing"),
    "firmware_bad": ("vehicles.cf2.thrust.firmware", "YYYY.MM"),
    "counts_map_without_counts": ("vehicles.cf1.thrust.counts_per_newton", "required"),
    "radio_uri_malformed": ("vehicles.cf1.radio_uri", "is not radio://"),
    "radio_uri_not_on_radio": ("vehicles.cf1.radio_uri", "not under radios.radio_a"),
    "radio_uri_same": ("vehicles.cf2.radio_uri", "same as vehicles.cf1"),
    "mocap_body_same": ("vehicles.cf2.mocap_body", "also vehicles.cf1"),
    "radio_unknown_vehicle": ("radios.radio_a.vehicles", "unknown vehicle 'cf9'"),
    "vehicle_on_no_radio": ("vehicles.cf2", "on no radio"),
    "vehicle_on_two_radios": ("radios.radio_b.vehicles", "also on radios.radio_a"),
    "rate_above_capacity": ("radios.radio_a.command_rate_hz", "exceeds capacity"),
    "radio_link_unknown": ("radios.radio_a.link", "must be one of"),
    "radio_takeover_unknown": ("radios.radio_a.takeover", "'guided', 'high_level_land'"),
    "handover_without_poses": ("radios.radio_a.extpose_rate_hz", "takeover = 'high_level_land'"),
    "radio_link_scheme": ("radios.radio_a.uri_prefix", "radio://"),
    "radio_rate_negative": ("radios.radio_b.command_rate_hz", "> 0"),
    "radios_same_dongle": ("radios.radio_b.uri_prefix", "same Crazyradio"),
    "cflib_with_mock_mocap": ("mocap.source", "real motion-capture"),
    "vicon_without_hostname": ("mocap.hostname", "required"),
    "replay_without_log": ("mocap.replay_log", "required"),
    "vehicle_name_bad": ("vehicles.cf 1", "name must match"),
    "slot_unknown_vehicle": ("formation.slots.cf9", "no such vehicle"),
    "slot_missing": ("formation.slots", "no slot for vehicle 'cf2'"),
    "slots_too_close": ("formation.slots.cf2", "min_slot_separation_m"),
    "separation_trips_formation": ("supervisor.separation", "inside the ellipsoid"),
    "mpc_separation_holds_slots": ("formation.mpc_separation", "inside the ellipsoid"),
    "mpc_separation_per_controller": ("controllers.default.separation", "per formation"),
    "mpc_separation_negative": ("formation.mpc_separation.xy_m", ">= 0"),
    "stack_too_tight": ("formation.slots.cf5", "to hover under the downwash above it"),
    "centre_infinite": ("formation.centre_start_m[0]", "inf"),
    "speed_nan": ("trajectory.speed_m_s", "NaN"),
    "override_unknown_vehicle": ("trajectory.traverse_override.cf9", "no such vehicle"),
    "traverse_leaves_geofence": ("trajectory.traverse_m", "outside supervisor.geofence"),
    "geofence_inverted": ("supervisor.geofence.max_m", "exceed min_m"),
    "controllers_unknown_vehicle": ("controllers.cf9", "no such vehicle"),
    "controller_variant_unknown": ("controllers.cf2.variant", "must be one of"),
    "controller_table_not_table": ("controllers.cf1", "must be a table"),
    "controller_horizon_too_short": ("controllers.default.horizon_steps", ">= 2"),
    "controller_thrust_above_vehicle": ("controllers.default.thrust_max_n", "exceeds cf2"),
    "supervisor_failsafe_unknown": ("supervisor.failsafe", "'land', 'cut'"),
    "supervisor_separation_missing": ("supervisor.separation", "missing"),
    "verdict_valid_too_short": ("supervisor.verdict_valid_s", "verdict_period_s"),
    "link_dead_nan": ("supervisor.link_dead_s", "NaN"),
    "link_dead_too_long": ("supervisor.link_dead_s", "<= 5.0"),
    "link_dead_ratio_above_warning": ("supervisor.link_dead_ack_ratio", "link_min_ack_ratio"),
    "command_latency_below_modelled": ("supervisor.command_latency_max_ms", "actuation_delay_s"),
    "mocap_stale_below_frame": ("supervisor.mocap_stale_s", "mocap frame"),
    "tcp_off_loopback_without_curve": ("bus.curve", "not a loopback"),
    "curve_key_missing": ("bus.curve.server_public_key_file", "not found"),
    "plant_unknown_key": ("plant.wind_speed", "unknown key"),
    "switched_off_unknown": ("plant.radio.switched_off", "'cf9' is not a vehicle"),
    "misaligned_unknown": ("plant.mocap.misaligned", "'cf9' is not a vehicle"),
    "logging_dir_under_file": ("logging.directory", "is a file, not a directory"),
    "ipc_dir_too_long": ("bus.ipc_dir", "over the 107-byte limit"),
    "vehicle_name_5000_chars": ("vehicles.cf" + "1" * 30 + "...", "at most 32"),
    "radio_uri_hex_case": ("vehicles.cf2.radio_uri", "same as vehicles.cf1"),
    "verdict_period_below_command": ("supervisor.verdict_period_s", "command period"),
    "slot_on_geofence_boundary": ("formation.slots.cf1", "on the boundary"),
    "recording_path_unwritable": ("viewer.recording_path", "is a file, not a directory"),
}


def test_every_bad_file_is_checked():
    assert {p.stem for p in BAD.glob("*.toml")} == set(BAD_FILES)


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_config_names_file_key_and_reason(name):
    key, words = BAD_FILES[name]
    path = BAD / f"{name}.toml"
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    message = format_error(err)
    assert f": {key}: " in message, message
    assert words in err.reason, message
    assert str(path) in message and "\n" not in message
    assert err.__cause__ is None and (err.__context__ is None or err.__suppress_context__)


def test_base_of_the_bad_files_is_valid(tmp_path):
    cfg = load_config(write(tmp_path, base_text()))
    assert cfg.vehicle_names == ("cf1", "cf2")


@pytest.mark.parametrize("target", ["missing.toml", "."])
def test_unreadable_paths_are_config_errors(tmp_path, target):
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path / target)
    assert format_error(info.value).startswith("config error: ")


def test_binary_file_is_a_config_error(tmp_path):
    path = tmp_path / "flight.toml"
    path.write_bytes(b"\xff\xfe\x00schema_version = 1")
    with pytest.raises(ConfigError):
        load_config(path)


@pytest.mark.parametrize(
    "poses_hz, watchdog, fits", [(20.0, "true", False), (5.0, "true", True), (20.0, "false", True)]
)
def test_a_radios_capacity_carries_every_uplink_packet_not_only_the_setpoints(
    tmp_path, poses_hz, watchdog, fits
):
    """400 Hz setpoints fit in 432 packets/s; with the poses (extpose_rate_hz), the watchdog's
    5 and cflib's 10 pings a second the link is over its capacity: the setpoints would lose."""
    text = (CONFIG / "tight_istack.toml").read_text()
    table = "[radios.radio_a]\n"
    assert table in text
    extra = (f"extpose_rate_hz = {poses_hz}\nemergency_stop_watchdog = {watchdog}\n"
             "capacity_packets_s = 432.0\n")  # fmt: skip
    text = text.replace(table, table + extra, 1).replace("capacity_packets_s = 880.0\n", "", 1)
    path = tmp_path / "flight.toml"
    path.write_text(text)
    if fits:
        assert load_config(path).radios["radio_a"].capacity_packets_s == 432.0
        return
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert err.value.key == "radios.radio_a.command_rate_hz"
    assert "1 vehicles x 435 packets/s" in err.value.reason and "20 Hz poses" in err.value.reason
