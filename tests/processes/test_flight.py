"""The process graph on loopback: a shortened dry-run flies and lands; a killed link,
controller or mocap process ends with every vehicle on the floor, nobody climbing and no two
vehicles close; malformed bus frames are counted and dropped."""

import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from groundstation.bus.zmq_bus import Bus
from groundstation.viz import paths
from groundstation.viz.readback import read_recording
from models.flightlog import read_flight_log
from tests.processes.helpers import (
    closest_approach,
    final_heights,
    highest_after,
    truth,
    worst_impact_speed,
)

pytestmark = pytest.mark.slow
CONFIGS = Path(__file__).parent / "configs"

GARBAGE = [
    b"state/cf1 \x00\x01not msgpack",
    b"verdict \x93\x01\xa7Verdict\x80",  # a Verdict frame without fields
    b"phase",  # no separator
    b"command/cf1 \xc1",
    b"heartbeat/supervisor \x93\x01\xa4Nope\x80",  # unknown message type
]


def test_dry_run_flies_lands_and_drops_malformed_frames(fly):
    injected = []

    def garbage(where):
        rogue = Bus(where)
        pub = rogue.publisher()
        time.sleep(0.2)  # let the connection come up (PUB/SUB drops while joining)
        for _ in range(20):
            for frame in GARBAGE:
                pub.send_raw(frame)
            time.sleep(0.005)
        injected.append(pub.sent)
        rogue.close()

    def inject(phase, launcher):
        if phase == "formation_hold":  # from a thread: the launcher's loop must go on
            threading.Thread(target=garbage, args=(launcher.bus.where,), daemon=True).start()

    report, launcher = fly("kill_istack.toml", on_phase=inject, viewer_mode="save")
    assert report.completed, report.text()
    phases = [t.target for t in report.phases]
    assert phases == ["arm", "takeoff", "formation_hold", "trajectory", "land", "disarm", "done"]
    assert all(h < 0.05 for h in final_heights(report).values()), final_heights(report)
    for v, s in report.vehicles.items():
        assert s.rmse_m < 0.15 and s.samples > 100, (v, s)
        assert s.ticks > 0 and not math.isnan(s.latency_p50_ms)
    assert all(code in (0, -15) for code in report.exit_codes.values()), report.exit_codes
    assert report.recording is not None and report.recording.stat().st_size > 10_000
    rec = read_recording(report.recording)
    for v in report.vehicles:  # the thrust each vehicle got, from its link process
        t, thrust = rec.scalars(paths.THRUST.path(v))
        assert t.size > 50 and float(thrust.max()) > 0.2, (v, t.size)

    assert injected == [len(GARBAGE) * 20]
    log = read_flight_log(report.run_dir)
    drops = [e for e in log.events() if e.kind == "bus_dropped"]
    droppers = {e.source for e in drops}
    assert {"ctl-radio_a", "supervisor", "link-radio_a", "launcher"} <= droppers, droppers
    procs = ("ctl-radio_a", "ctl-radio_b", "link-radio_a", "link-radio_b", "mocap", "plant")
    for process in procs:
        assert (report.run_dir / f"{process}.out").exists()
    assert {"launcher", "mocap", "plant"} <= {p.name.split(".")[1] for p in
                                               report.run_dir.glob("*.csv")}  # fmt: skip


def kill_in_hold(name):
    """An on_phase callback killing ``name`` 1 s into the formation hold (from a thread: the
    launcher's loop must not stop), and the flight time of the kill."""
    killed = {}

    def kill_later(launcher):
        time.sleep(1.0)
        killed["t_s"] = launcher.clock.now()
        launcher.kill(name)

    def on_phase(phase, launcher):
        if phase == "formation_hold" and not killed:
            threading.Thread(target=kill_later, args=(launcher,), daemon=True).start()

    return killed, on_phase


def assert_landed_apart(report, t_s: float) -> None:
    """After a fault at ``t_s``: everyone on the floor, nobody climbed more than 0.3 m, no two
    vehicle centres closer than 0.1 m (the plant's collision event fires only under 0.05 m)."""
    heights = final_heights(report)
    assert all(h < 0.05 for h in heights.values()), heights
    start = start_heights(report, t_s)
    climbed = highest_after(report, t_s)
    assert all(climbed[v] < start[v] + 0.3 for v in start), (start, climbed)
    assert closest_approach(report, t_s) > 0.1


def start_heights(report, t_s):
    return {v: float(p[t <= t_s, 2][-1]) for v, (t, p) in truth(report).items()}


def test_killing_a_link_process_hands_its_radio_to_the_standby_before_anyone_climbs(fly):
    """The bottom vehicle's link: it holds a thrust above its weight (the downwash of the
    one above), so a held setpoint makes it climb into the vehicle above; its hot standby
    takes the radio at once and the launcher starts a new standby."""
    killed, on_phase = kill_in_hold("link-radio_b")
    report, launcher = fly("kill_istack.toml", on_phase=on_phase)
    assert "link-radio_b" in report.aborted
    assert [t.target for t in report.phases][-3:] == ["abort", "disarm", "done"]
    log = read_flight_log(report.run_dir)
    assert any(e.kind == "process_restart" and "link-radio_b" in e.detail for e in log.events())
    assert any(e.kind == "standby_took_over" for e in log.events())
    t_cmd, _ = log.commands("cf3")
    assert np.any(t_cmd > killed["t_s"] + 0.05), "the restarted link process commands cf3"
    assert not [e for e in log.events() if e.kind == "emergency_stop"], "restarted in time"
    assert_landed_apart(report, killed["t_s"])


def test_a_slow_link_restart_leaves_the_vehicle_to_the_firmware(fly):
    """The control experiment of the test above: without the hot standby and with the restart
    held back 1.5 s, the firmware holds cf3's last setpoint until its emergency-stop watchdog
    stops and locks it (it falls), which the standby above never lets happen."""
    killed, on_phase = kill_in_hold("link-radio_b")
    report, launcher = fly("kill_istack.toml", on_phase=on_phase, restart_delay_s=1.5,
                           standbys=False)  # fmt: skip
    log = read_flight_log(report.run_dir)
    stops = [e for e in log.events() if e.kind == "emergency_stop" and e.vehicle == "cf3"]
    assert stops and stops[0].t_s > killed["t_s"], [e.kind for e in log.events()]


def test_killing_a_controller_process_hands_its_vehicles_to_the_link_process(fly):
    killed, on_phase = kill_in_hold("ctl-radio_a")
    report, launcher = fly("kill_istack.toml", on_phase=on_phase)
    assert [t.target for t in report.phases][-3:] == ["abort", "disarm", "done"]
    log = read_flight_log(report.run_dir)
    kinds = {(e.source, e.kind) for e in log.events()}
    assert ("link-radio_a", "controller_lost") in kinds, kinds
    assert_landed_apart(report, killed["t_s"])
    assert worst_impact_speed(report) < 1.0


def test_killing_mocap_hands_the_motion_capture_to_its_standby_and_lands(fly):
    """The mocap process's hot standby opens the source at once (the mock's frames over the
    bus); the states stop for less than the link guards' blind window, so nobody is cut when
    it ends (a mocap process restarted from nothing took 0.4-1.9 s, and the bottom vehicle
    fell): everyone lands, nobody climbs, nobody close to another."""
    killed, on_phase = kill_in_hold("mocap")
    report, launcher = fly("kill_istack.toml", on_phase=on_phase)
    assert "mocap" in report.aborted
    assert_landed_apart(report, killed["t_s"])
    log = read_flight_log(report.run_dir)
    events = log.events()
    assert any(e.kind == "standby_took_over" and e.source == "mocap-standby" for e in events)
    cuts = [e.detail for e in events if e.kind == "link_failsafe" and "no state for" in e.detail]
    assert not cuts, cuts
    assert worst_impact_speed(report) < 1.2


def test_ctrl_c_lands_then_stops_every_child_in_bounded_time(fly):
    pressed = {}

    def press(launcher):
        time.sleep(0.5)
        pressed["t_s"] = launcher.clock.now()
        os.kill(os.getpid(), signal.SIGINT)  # what Ctrl-C does to the launcher

    def on_phase(phase, launcher):
        if phase == "formation_hold" and not pressed:
            threading.Thread(target=press, args=(launcher,), daemon=True).start()
        if phase == "done":
            pressed["done"] = time.monotonic()

    report, launcher = fly("kill_istack.toml", on_phase=on_phase)
    stopped = time.monotonic()
    assert report.aborted == "interrupted (Ctrl-C)"
    phases = [t.target for t in report.phases]
    assert phases[-3:] == ["abort", "disarm", "done"]
    assert phases[-4] in ("formation_hold", "trajectory")
    assert all(h < 0.05 for h in final_heights(report).values())
    assert all(c.popen.poll() is not None for c in launcher.children.values())
    assert stopped - pressed["done"] < launcher.options.shutdown_timeout_s + 1.0
    assert all(code in (0, -15) for code in report.exit_codes.values()), report.exit_codes


def test_a_lost_controller_can_hand_its_vehicle_to_the_firmwares_high_level_commander(fly):
    """takeover = "high_level_land": the link process moves cf1 (the top one) out of the
    stack, then hands its landing to its onboard high-level commander through cflib, which
    the plant's firmware flies from the poses the link fed it."""
    killed, on_phase = kill_in_hold("ctl-radio_a")
    report, launcher = fly("kill_istack_handover.toml", on_phase=on_phase)
    log = read_flight_log(report.run_dir)
    events = log.events()
    handed = [e for e in events if e.kind == "link_failsafe" and e.vehicle == "cf1"
              and "onboard high-level commander" in e.detail]  # fmt: skip
    assert handed and handed[0].t_s > killed["t_s"], [(e.kind, e.detail) for e in events]
    plant = {e.kind for e in events if e.source == "plant" and e.vehicle == "cf1"}
    assert "high_level_land" in plant and "high_level_stop" in plant, plant
    assert "high_level_refused" not in plant and "emergency_stop" not in plant
    assert_landed_apart(report, killed["t_s"])
    assert worst_impact_speed(report) < 1.0


def test_a_standby_taking_the_radio_of_a_handed_over_vehicle_lands_it_too(fly):
    """Two faults: cf1's controller dies in the hold and its link process hands cf1's landing
    to the onboard high-level commander; then that link process dies during the landing.
    Its standby's guard starts fresh (it knows nothing of the hand-over) and must not drop
    cf1: with the controller silent it counts cf1 as flying at its weight's thrust, takes it
    over 0.1 s later and, out of the stack's column already, hands it over again at once (no
    second sideways move; the firmware, landing still, refuses the second land and lands on)
    and keeps feeding the emergency-stop watchdog its predecessor armed (handed over before
    any thrust, it once did not, and the firmware stopped cf1 mid-landing: 3.8 m/s); cf1
    lands without falling, and apart from cf3."""
    killed = {}

    def inject(launcher):
        time.sleep(1.0)
        killed["t_s"] = launcher.clock.now()
        launcher.kill("ctl-radio_a")
        events = launcher.run_dir / "events.link-radio_a.csv"
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline:
            if events.exists() and "high-level commander" in events.read_text(errors="replace"):
                time.sleep(0.3)  # into the onboard landing
                killed["link_t_s"] = launcher.clock.now()
                launcher.kill("link-radio_a")
                return
            time.sleep(0.02)

    def on_phase(phase, launcher):
        if phase == "formation_hold" and not killed:
            threading.Thread(target=inject, args=(launcher,), daemon=True).start()

    report, launcher = fly("kill_istack_handover.toml", on_phase=on_phase)
    assert "link_t_s" in killed, "cf1 was never handed over"
    events = read_flight_log(report.run_dir).events()
    took = [e for e in events if e.kind == "standby_took_over" and e.t_s > killed["link_t_s"]]
    assert took and took[0].source == "link-radio_a-standby", [(e.source, e.kind) for e in events]
    assert_landed_apart(report, killed["t_s"])
    assert worst_impact_speed(report) < 1.2


def test_a_rigid_body_defined_off_the_vehicles_forward_is_refused_before_arming(fly, tmp_path):
    """cf1's rigid body is defined with its x axis along the vehicle's left (the mock mocap's
    ``misaligned``): its link reads cf1's onboard yaw (0: the heading at power-on) before it
    sends any pose, the mocap says 90 deg, and the launcher refuses to arm, naming cf1 alone;
    nothing flies (the test interrupts the launcher once it has refused)."""
    text = (CONFIGS / "kill_istack.toml").read_text()
    config = tmp_path / "misaligned.toml"
    config.write_text(text + '\n[plant.mocap]\nmisaligned = ["cf1"]\n')
    said = []

    def say(line):
        said.append(line)
        if line.startswith("refusing to arm"):
            os.kill(os.getpid(), signal.SIGINT)

    report, launcher = fly(config, say=say)
    refused = [line for line in said if line.startswith("refusing to arm")]
    assert refused, said
    assert "cf1: mocap yaw 90 deg but onboard yaw 0 deg" in refused[0], refused[0]
    assert "cf3" not in refused[0]
    assert "arm" not in [t.target for t in report.phases]
    log = read_flight_log(report.run_dir)
    for v in ("cf1", "cf3"):
        _, commands = log.commands(v)
        assert not np.any(commands[:, 0] > 0.0), f"{v} was sent thrust"
