"""Setup errors before anything starts, shown on the dry-run's fake dongle and with a real
motion-capture host that does not answer: one line naming the vehicle or host, exit status
2, no run or socket directory left behind."""

import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from groundstation import preflight
from groundstation.cli import main
from groundstation.errors import SetupError

ROOT = Path(__file__).parents[2]
MAIN = ROOT / "config" / "tight_istack.toml"


def variant(tmp_path, extra: str = "", sub=()) -> Path:
    """The main job (dry-run) with TOML appended and (pattern, replacement) substitutions."""
    text = MAIN.read_text()
    for pattern, repl in sub:
        text = re.sub(pattern, repl, text)
    path = tmp_path / "setup.toml"
    path.write_text(text + "\n" + extra)
    return path


@pytest.fixture
def nothing_left(tmp_path, monkeypatch):
    """A run root and a temporary directory that must both stay empty."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    runs = tmp_path / "runs"
    yield runs
    assert not runs.exists(), "no run directory is left behind"
    assert not list(tmp.iterdir()), "no socket directory is left behind"


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_a_vehicle_that_does_not_answer_stops_the_dry_run_with_one_line(tmp_path):
    """Run as a user would: a child python, its stderr and exit status."""
    cfg = variant(tmp_path, '[plant.radio]\nswitched_off = ["cf2"]\n')
    runs = tmp_path / "runs"
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "TMPDIR": str(tmp_path)}
    done = subprocess.run(
        [sys.executable, "-m", "groundstation", "dry-run", str(cfg), "--run-root", str(runs)],
        capture_output=True, text=True, timeout=120, env=env, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    err = done.stderr.strip().splitlines()
    assert len(err) == 1, err
    assert "vehicles.cf2: nothing answers at radio://1/90/2M/E7E7E7E702" in err[0]
    assert not runs.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("gs-")]


def test_a_firmware_the_calibration_was_not_made_for_refuses_to_arm(tmp_path, nothing_left,
                                                                     capsys):  # fmt: skip
    cfg = variant(tmp_path, '[plant.firmware]\nrelease = "2025.12"\n')
    assert main(["dry-run", str(cfg), "--run-root", str(nothing_left)]) == 2
    line = one_line(capsys)
    assert "vehicles.cf1: radio://0/80/2M/E7E7E7E701 reports firmware '2025.12', " \
           "calibrated for '2026.04'" in line and "refusing to arm" in line  # fmt: skip


def test_another_platform_than_the_recorded_one_refuses_to_arm(tmp_path, nothing_left, capsys):
    cfg = variant(tmp_path, '[plant.firmware]\ndevice_type = "Crazyflie Bolt"\n')
    assert main(["dry-run", str(cfg), "--run-root", str(nothing_left)]) == 2
    assert "is a 'Crazyflie Bolt', calibrated as a 'Crazyflie 2.1'" in one_line(capsys)


def test_the_shipped_dry_run_passes_every_check():
    from groundstation.config import load_config

    for name in ("tight_istack.toml", "two_stack.toml", "single.toml"):
        preflight.check_setup(load_config(ROOT / "config" / name))


def hardware(tmp_path, mocap: str) -> Path:
    """The main job on real Crazyradios with a network mocap source."""
    return variant(tmp_path, sub=[(r'(?m)^dongle = "fake"$', 'dongle = "crazyradio"'),
                                  (r'(?m)^source = "mock"$', mocap)])  # fmt: skip


@pytest.fixture
def radios_answer(monkeypatch):
    """Crazyradios plugged in, with the vehicles answering (the fake dongle's emulated ones)."""
    from dataclasses import replace

    monkeypatch.setattr(preflight, "probe_crazyradio", lambda index: "")
    fake = preflight.open_radio

    def open_radio(config, radio):
        rc = replace(config.radios[radio], dongle="fake")
        return fake(replace(config, radios={**config.radios, radio: rc}), radio)

    monkeypatch.setattr(preflight, "open_radio", open_radio)


def test_a_mocap_host_that_does_not_answer_stops_fly_with_one_line(
    tmp_path, nothing_left, radios_answer, capsys
):
    """libmotioncapture's own Vicon connection (it blocks with no server) in a child process
    the check kills after the bounded wait."""
    mocap = 'source = "vicon"\nhostname = "127.0.0.1"\nconnect_timeout_s = 1.0'
    assert main(["fly", str(hardware(tmp_path, mocap)), "--run-root", str(nothing_left)]) == 2
    assert one_line(capsys).startswith("setup error: mocap: vicon at '127.0.0.1': ")


class Frames:
    """A connected mocap source whose frames show only ``bodies`` (VRPN with no server
    "connects" and sends frames without bodies)."""

    def __init__(self, bodies=()):
        self.rigid_bodies = {}
        self.bodies = bodies
        self.closed = False

    def wait_for_next_frame(self, timeout_s):
        self.rigid_bodies = dict.fromkeys(self.bodies)
        return True

    def close(self):
        self.closed = True


def test_a_mocap_host_that_never_shows_a_vehicle_names_the_bodies(tmp_path, radios_answer,
                                                                  monkeypatch):  # fmt: skip
    from groundstation.config import load_config

    cfg = load_config(hardware(tmp_path, 'source = "vrpn"\nhostname = "127.0.0.1"\n'
                                         "connect_timeout_s = 0.2"))  # fmt: skip
    source = Frames(bodies=("cf2",))
    monkeypatch.setattr(preflight, "open_motion_capture", lambda config: source)
    says = r"mocap: vrpn at '127.0.0.1': \d+ frames without body cf1 \(cf1\), cf3 \(cf3\) within"
    with pytest.raises(SetupError, match=says):
        preflight.check_setup(cfg)
    assert source.closed
    source = Frames(bodies=("cf1", "cf2", "cf3"))
    preflight.check_setup(cfg)
    assert source.closed


def test_the_record_must_match_what_the_firmware_reports():
    from drivers.radio.setpoint import ThrustCalibration

    rec = ThrustCalibration("2026.04", 0.18, device_type="Crazyflie 2.1")
    assert rec.firmware_mismatch("2026.04", "Crazyflie 2.1") == ""
    assert "does not report its firmware" in rec.firmware_mismatch("", "")
    assert "reports firmware '2026.05'" in rec.firmware_mismatch("2026.05", "Crazyflie 2.1")
    assert ThrustCalibration("2026.04", 0.18).firmware_mismatch("2026.04", "anything") == ""
    with pytest.raises(SetupError, match="vehicles.cf1: nothing answers"):
        from groundstation.config import load_config

        cfg = load_config(ROOT / "config" / "single.toml")
        from dataclasses import replace

        plant = replace(cfg.plant, radio=replace(cfg.plant.radio, switched_off=("cf1",)))
        preflight.check_vehicles(replace(cfg, plant=plant))


def test_the_link_process_refuses_to_arm_a_vehicle_swapped_after_the_check():
    from types import SimpleNamespace

    from drivers.radio.base import LinkError
    from groundstation.config import load_config
    from groundstation.processes.link import _check_calibrations

    cfg = load_config(ROOT / "config" / "single.toml")

    class Link:
        closed = False

        def __init__(self, release):
            self.info = SimpleNamespace(release=release, device_type="Crazyflie 2.1")

        def firmware(self, vehicle):
            return self.info

        def close(self):
            self.closed = True

    good = Link("2026.04")
    _check_calibrations(cfg, good, ["cf1"])
    assert not good.closed
    bad = Link("2025.12")
    with pytest.raises(LinkError, match="cf1: reports firmware '2025.12'.*refusing to arm"):
        _check_calibrations(cfg, bad, ["cf1"])
    assert bad.closed
