"""The dry-run's radio path end to end without the process graph: the registry's cflib link on
the fake dongle, the fake-air sockets, and the plant process's World fed the raw packets."""

import time
from pathlib import Path

import pytest

from drivers import registry
from drivers.radio.setpoint import Setpoint, encode_setpoint
from groundstation.config import load_config
from groundstation.processes.plant import PlantThread
from tests.unit.test_cflib_link import wait_until

ROOT = Path(__file__).resolve().parents[2]


class Clock:
    def __init__(self):
        self.t0 = time.monotonic()

    def now(self):
        return time.monotonic() - self.t0


@pytest.fixture
def dry_run(tmp_path):
    text = (ROOT / "config" / "single.toml").read_text()
    text += f'\n[bus]\nipc_dir = "{tmp_path}"\n'
    path = tmp_path / "single.toml"
    cache = f'[radios.radio_a]\ntoc_cache_dir = "{tmp_path}/toc"'
    path.write_text(text.replace("[radios.radio_a]", cache))
    cfg = load_config(path)
    clock = Clock()
    loop = PlantThread(cfg, tmp_path, clock.now)
    loop.start()
    ctx = registry.EdgeContext(None, None, clock, ipc_dir=tmp_path)
    link = registry.radio_link(cfg, "radio_a", ctx)
    yield cfg, link, loop
    link.close()
    loop.stop()


def test_the_plant_flies_what_reaches_it_through_cflib(dry_run):
    cfg, link, loop = dry_run
    link.connect(20.0)
    kinds = [e.kind for e in loop.events]
    # roll and pitch to rate mode and the Kalman estimator, before any thrust
    assert kinds.count("param_set") == 3
    for _ in range(20):
        link.send_setpoint("cf1", Setpoint(0.0, 0.0, 0.0, 0))  # release the thrust lock
        time.sleep(0.005)
    climb = encode_setpoint(1.3 * cfg.vehicles["cf1"].mass_kg * 9.81, (0, 0, 0),
                            cfg.vehicles["cf1"].thrust)  # fmt: skip

    def fly():
        link.send_setpoint("cf1", climb)
        return loop.true_state("cf1")[2] > 0.1

    assert wait_until(fly, timeout_s=10.0)
    assert "thrust_locked" not in [e.kind for e in loop.events]
    assert wait_until(lambda: link.stats("cf1").battery_v > 0)


def test_an_emergency_stop_through_cflib_locks_the_plants_vehicle(dry_run):
    cfg, link, loop = dry_run
    link.connect(20.0)
    link.emergency_stop("cf1")
    assert wait_until(lambda: "emergency_stop" in [e.kind for e in loop.events])
    assert wait_until(lambda: loop.firmware_mode("cf1") == "locked")


def test_the_emulator_logs_the_plants_gyro(dry_run):
    cfg, link, loop = dry_run
    link.connect(20.0)
    samples = []
    link.start_log("cf1", ["gyro.x", "gyro.y", "gyro.z", "stateEstimate.z"], 20,
                   lambda t, data: samples.append(data))  # fmt: skip
    assert wait_until(lambda: len(samples) > 5)
    assert samples[-1]["stateEstimate.z"] == pytest.approx(cfg.vehicles["cf1"].pad_m[2], abs=1e-3)
    assert samples[-1]["gyro.x"] == 0.0  # on its pad


def test_a_landing_handed_over_through_cflib_is_flown_by_the_plants_firmware(dry_run):
    """cflib's notify-setpoint-stop and high-level land, packed by cflib, reach the plant's
    firmware through the fake dongle; it lands from the estimate the poses sent beside the
    setpoints built (drivers.radio.vehicle_sender, models.plant.firmware_hl)."""
    cfg, link, loop = dry_run
    link.connect(20.0)
    for _ in range(20):
        link.send_setpoint("cf1", Setpoint(0.0, 0.0, 0.0, 0))  # release the thrust lock
        time.sleep(0.005)
    weight = cfg.vehicles["cf1"].mass_kg * 9.81
    climb = encode_setpoint(1.3 * weight, (0, 0, 0), cfg.vehicles["cf1"].thrust)

    top = [0.0]  # the highest true height so far [m]

    def pose():
        x = loop.true_state("cf1")
        link.send_extpose("cf1", x[0:3], x[6:10])
        top[0] = max(top[0], float(x[2]))
        return x

    def fly():
        link.send_setpoint("cf1", climb)
        return pose()[2] > 0.3

    assert wait_until(fly, timeout_s=10.0)
    link.hand_over_landing("cf1", 0.0, 2.0)
    link.send_setpoint("cf1", climb)  # dropped: the vehicle belongs to its firmware now

    def kinds():
        return [e.kind for e in loop.events]

    assert wait_until(lambda: pose() is not None and "high_level_land" in kinds())
    assert wait_until(lambda: pose()[2] < 0.03 and "high_level_stop" in kinds(), 10.0)
    assert "high_level_refused" not in kinds()
    land = next(e for e in loop.events if e.kind == "high_level_land")
    stop = next(e for e in loop.events if e.kind == "high_level_stop")
    assert stop.t_s - land.t_s == pytest.approx(2.0, abs=0.02), "its plan's duration"
    # from the estimate the poses built: in the air, never above where the vehicle went (the
    # newest pose can be a few frames old on a loaded machine, so not exactly where it was)
    start = float(land.detail.split("from ")[1].split(" m")[0])
    assert 0.05 < start < top[0] + 0.05, land.detail
    time.sleep(0.2)
    x, world = loop.true_state("cf1"), loop.world  # world.state: an immutable PlantState
    assert x[2] < 0.03 and abs(x[5]) < 0.05, "on the floor"
    assert world.plant.rotor_commands(world.state).max() < 1e-9, "motors off"
