"""The bench tools run against the fake dongle: the sign test passes on the correct chain and
fails when a sign is wrong; the thrust calibration recovers the plant firmware's THRUST_MAX
from a hover flown with a wrong configured calibration."""

import json
from pathlib import Path

import pytest

from tools import bench_signs, calibrate_thrust

ROOT = Path(__file__).resolve().parents[2]


def dry_run_config(tmp_path, replace=()):
    text = (ROOT / "config" / "single.toml").read_text()
    for old, new in replace:
        assert old in text
        text = text.replace(old, new)
    text = text.replace("[radios.radio_a]", f'[radios.radio_a]\ntoc_cache_dir = "{tmp_path}"')
    path = tmp_path / "single.toml"
    path.write_text(text)
    return str(path)


def test_the_sign_test_passes_every_axis_on_the_fake_dongle(tmp_path, capsys):
    assert bench_signs.main([dry_run_config(tmp_path), "--hold-s", "0.6", "--json"]) == 0
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert report["passed"]
    assert set(report["vehicles"]["cf1"]) == {"roll", "pitch", "yaw"}


def test_the_sign_test_fails_an_axis_whose_sign_is_wrong(tmp_path, monkeypatch, capsys):
    real = bench_signs.encode_setpoint

    def pitch_flipped(thrust, rates, cal):
        p, q, r = rates
        return real(thrust, (p, -q, r), cal)

    monkeypatch.setattr(bench_signs, "encode_setpoint", pitch_flipped)
    assert bench_signs.main([dry_run_config(tmp_path), "--hold-s", "0.6", "--json"]) == 1
    axes = json.loads(capsys.readouterr().out.splitlines()[-1])["vehicles"]["cf1"]
    assert [a for a, r in axes.items() if not r["passed"]] == ["pitch"]


def test_the_hover_fit_recovers_the_firmwares_thrust_max(tmp_path, capsys):
    wrong = [
        ("max_thrust_per_motor_n = 0.18", "max_thrust_per_motor_n = 0.15"),
        ("[controllers.default]", "[controllers.default]\nthrust_max_n = 0.59"),
    ]
    args = [dry_run_config(tmp_path, wrong), "--vehicle", "cf1", "--hover-s", "3", "--json"]
    assert calibrate_thrust.main(args) == 0
    fit = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert fit["thrust_max_per_motor_n"] == pytest.approx(0.18, rel=0.02)  # the plant's build
    assert fit["configured_counts_per_newton"] == pytest.approx(65535 / (4 * 0.15))
    # the record names the firmware the vehicle reported (the pre-flight check compares it)
    assert (fit["firmware"], fit["device_type"]) == ("2026.04", "Crazyflie 2.1")
    assert 'device_type = "Crazyflie 2.1"' in calibrate_thrust.table(fit)
