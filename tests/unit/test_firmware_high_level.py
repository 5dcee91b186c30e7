"""The simulated firmware's high-level commander: a hand-over (notify setpoint stop, then
land) flown from the onboard estimate the external poses feed, its own decoder of the
high-level packets, and the legacy setpoint that takes the vehicle back.

The packets are packed here from the firmware's structs (crtp_commander_high_level.c,
crtp_commander_generic.c), the way cflib's high_level_commander.py and commander.py pack
them, never with the ground encoder."""

import math
import struct

import numpy as np
import pytest

from models.plant import firmware_wire as wire
from models.plant.firmware_hl import rest_to_rest
from models.plant.firmware_log import FirmwareLog
from models.plant.firmware_toc import PARAM_ID, rate_mode_params
from models.plant.layout import Z
from models.plant.plant import Plant
from models.plant.settings import PlantSettings
from models.plant.vehicle import VehicleSpec
from tests.unit.test_firmware_model import VP, WEIGHT, fly, hover_payload, plant_of

NOTIFY = wire.CrtpPacket(7, 1, struct.pack("<BI", 0, 0))
PERIOD_S = 0.005  # the test's radio: a packet every 5 ms


def land(height_m, duration_s, yaw=0.0, use_current_yaw=True, group_mask=0):
    data = struct.pack("<BBff?f", 8, group_mask, height_m, yaw, use_current_yaw, duration_s)
    return wire.CrtpPacket(8, 0, data)


def stop(group_mask=0):
    return wire.CrtpPacket(8, 0, struct.pack("<BB", 3, group_mask))


def extpose(plant, state):
    x = plant.true_state(state, "cf1")
    return wire.CrtpPacket(6, 1, struct.pack("<Bfffffff", 8, *x[0:3], *x[6:10]))


def yaw_deg(x):
    qx, qy, qz, qw = x[6:10]
    return math.degrees(math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))


@pytest.fixture(scope="module")
def plant():
    return plant_of()


def hovering(plant, seconds=0.3):
    """cf1 hovering at 1 m on legacy setpoints, its poses streamed to its estimator."""
    state = plant.initial_state(airborne=True)
    return fly(plant, state, lambda t: [hover_payload()], seconds)[0]


def fly_poses(plant, state, seconds, extra=None):
    """Only external poses (and ``extra(t)`` packets) for ``seconds``; the trace of
    (t, true state) and the events."""
    trace, events = [], []
    t_end = state.t_s + seconds
    while state.t_s < t_end - 1e-9:
        packets = [extpose(plant, state)] + (extra(state.t_s) if extra else [])
        state, ev = plant.step(state, {"cf1": packets}, state.t_s + PERIOD_S)
        trace.append((state.t_s, plant.true_state(state, "cf1")))
        events += ev
    return state, trace, events


def test_the_planner_profile_is_rest_to_rest():
    assert rest_to_rest(0.0) == (0.0, 0.0, 0.0) and rest_to_rest(1.0)[0] == pytest.approx(1.0)
    assert rest_to_rest(1.0)[1:] == (0.0, 0.0) and rest_to_rest(0.5)[0] == pytest.approx(0.5)
    taus = np.linspace(0.0, 1.0, 101)
    s = [rest_to_rest(t)[0] for t in taus]
    assert np.all(np.diff(s) >= 0.0), "monotonic: a landing never climbs"


def test_the_decoder_reads_the_high_level_structs():
    got = wire.decode(land(0.05, 2.5, yaw=1.0, use_current_yaw=False, group_mask=2))
    assert got == wire.HighLevelLand(pytest.approx(0.05), 2.5, 1.0, False, 2)
    assert wire.decode(stop(0)) == wire.HighLevelStop(0)
    take_off = wire.CrtpPacket(8, 0, struct.pack("<BBff?f", 7, 0, 1.0, 0.0, True, 2.0))
    assert wire.decode(take_off) == wire.HighLevelOther(7)
    assert isinstance(wire.decode(wire.CrtpPacket(8, 0, b"\x08\x00")), wire.Undecoded)


def test_a_vehicle_handed_over_at_1_m_lands_in_its_duration_and_stops_on_the_floor(plant):
    state = hovering(plant)
    state, _, _ = fly_poses(plant, state, 0.1)  # the estimator has poses
    x0 = plant.true_state(state, "cf1")
    assert x0[2] == pytest.approx(1.0, abs=0.05)
    duration = 2.5
    t0 = state.t_s
    state, events = plant.step(state, {"cf1": [NOTIFY, land(0.0, duration)]}, t0 + PERIOD_S)
    assert [e.kind for e in events] == ["high_level_land"], events
    state, trace, events = fly_poses(plant, state, duration + 1.0)
    t = np.array([t for t, _ in trace]) - t0
    z = np.array([x[2] for _, x in trace])
    assert z.max() < x0[2] + 0.02, "no climb"
    mid = z[np.searchsorted(t, duration / 2)]
    assert mid == pytest.approx((x0[2] + 0.0) / 2, abs=0.1), "it follows the plan"
    touchdown = t[np.argmax(z < 0.03)]
    assert 0.6 * duration < touchdown < duration + 0.1, touchdown
    stops = [e for e in events if e.kind == "high_level_stop"]
    assert len(stops) == 1 and stops[0].t_s - t0 == pytest.approx(duration, abs=0.02)
    x = plant.true_state(state, "cf1")
    assert x[2] < 0.03 and abs(x[5]) < 0.05, "down on the floor, at rest"
    assert np.abs(x[0:2] - x0[0:2]).max() < 0.05, "straight down"
    assert plant.rotor_commands(state).max() < 1e-9, "the stopped planner's motors are off"


def test_the_landing_keeps_its_yaw_or_turns_to_the_commanded_one(plant):
    state = hovering(plant)
    state, _, _ = fly_poses(plant, state, 0.1)
    yaw0 = yaw_deg(plant.true_state(state, "cf1"))
    state, _ = plant.step(state, {"cf1": [NOTIFY, land(0.3, 1.5, 0.0, True)]}, state.t_s + 0.005)
    state, _, _ = fly_poses(plant, state, 1.4)
    assert yaw_deg(plant.true_state(state, "cf1")) == pytest.approx(yaw0, abs=2.0)

    state = hovering(plant)
    state, _, _ = fly_poses(plant, state, 0.1)
    turn = land(0.3, 2.0, math.radians(30.0), use_current_yaw=False)
    state, _ = plant.step(state, {"cf1": [NOTIFY, turn]}, state.t_s + 0.005)
    state, _, _ = fly_poses(plant, state, 1.95)
    assert yaw_deg(plant.true_state(state, "cf1")) == pytest.approx(30.0, abs=3.0)


def test_without_external_poses_the_high_level_commander_does_not_fly(plant):
    state = hovering(plant)  # setpoints only: the estimator never got a pose
    state, events = plant.step(state, {"cf1": [NOTIFY, land(0.0, 2.5)]}, state.t_s + 0.005)
    assert [e.kind for e in events] == ["high_level_refused"]
    assert "no position estimate" in events[0].detail
    # the notification relaxed the priority to a planner that is stopped: its null setpoint
    state, _ = fly(plant, state, [], 0.03)
    assert plant.rotor_commands(state).max() < 1e-9, "motors off: no landing is flown"


def test_poses_reach_the_estimate_only_through_the_kalman_estimator(plant):
    params = rate_mode_params()
    params["stabilizer.estimator"] = 0.0  # the boot default: the complementary filter
    state = plant.initial_state(airborne=True, params=params)
    state, _, _ = fly_poses(plant, state, 0.1, extra=lambda t: [hover_payload()])
    state, events = plant.step(state, {"cf1": [NOTIFY, land(0.0, 2.0)]}, state.t_s + 0.005)
    assert [e.kind for e in events] == ["high_level_refused"]
    assert "stabilizer.estimator" in events[0].detail

    state = plant.initial_state(airborne=True, params=params)
    kalman = wire.CrtpPacket(2, 2, struct.pack("<HB", PARAM_ID["stabilizer.estimator"], 2))
    state, events = plant.step(state, {"cf1": [kalman]}, state.t_s + 0.005)
    assert [e.kind for e in events] == ["param_set"] and "Kalman" in events[0].detail
    state, _, _ = fly_poses(plant, state, 0.1, extra=lambda t: [hover_payload()])
    state, events = plant.step(state, {"cf1": [NOTIFY, land(0.0, 2.0)]}, state.t_s + 0.005)
    assert [e.kind for e in events] == ["high_level_land"]


def test_a_land_without_the_notification_does_not_take_the_vehicle(plant):
    state = hovering(plant)
    state, _, _ = fly_poses(plant, state, 0.05)
    state, events = plant.step(state, {"cf1": [land(0.0, 2.0)]}, state.t_s + 0.005)
    assert [e.kind for e in events] == ["high_level_land"]
    assert "no notify first" in events[0].detail
    sp_ratio = Z.index("sp_ratio")
    held = state.z[0, sp_ratio]
    state, _, _ = fly_poses(plant, state, 0.3)
    assert state.z[0, sp_ratio] == held, "the last legacy setpoint still flies"


def test_a_legacy_setpoint_after_the_hand_over_takes_the_vehicle_back(plant):
    state = hovering(plant)
    state, _, _ = fly_poses(plant, state, 0.1)
    state, _ = plant.step(state, {"cf1": [NOTIFY, land(0.0, 3.0)]}, state.t_s + 0.005)
    state, trace, _ = fly_poses(plant, state, 1.0)
    assert trace[-1][1][5] < -0.1, "descending under the high-level commander"
    climb = hover_payload(thrust=1.15 * WEIGHT)
    state, trace, events = fly_poses(plant, state, 1.0, extra=lambda t: [climb])
    assert trace[-1][1][5] > 0.1, "the legacy setpoint flies it (it climbs), not the planner"
    assert not [e for e in events if e.kind.startswith("high_level")]
    # the planner was stopped by that setpoint: silence now is the commander watchdog's
    state, _, events = fly_poses(plant, state, 0.6)
    assert "watchdog_level" in [e.kind for e in events]


def test_a_high_level_stop_cuts_the_motors_and_other_groups_are_ignored(plant):
    state = hovering(plant)
    state, _, _ = fly_poses(plant, state, 0.1)
    state, _ = plant.step(state, {"cf1": [NOTIFY, land(0.0, 3.0)]}, state.t_s + 0.005)
    state, _, events = fly_poses(plant, state, 0.3, extra=lambda t: [stop(group_mask=4)])
    assert {e.kind for e in events} == {"high_level_refused"}
    assert plant.rotor_commands(state).max() > 0.01, "not its group: still landing"
    state, _, _ = fly_poses(plant, state, 0.02, extra=lambda t: [stop()])
    assert plant.rotor_commands(state).max() < 1e-9


def test_the_commander_state_travels_in_the_plant_state(plant):
    state = hovering(plant)
    state, _, _ = fly_poses(plant, state, 0.1)
    state, _ = plant.step(state, {"cf1": [NOTIFY, land(0.0, 2.0)]}, state.t_s + 0.005)
    branch = state
    a, _, _ = fly_poses(plant, branch, 0.5)
    plant.initial_state()  # a boot of another run in between changes nothing
    b, _, _ = fly_poses(plant, branch, 0.5)
    assert np.array_equal(a.data, b.data), "stepping from a state is deterministic"


def test_the_onboard_yaw_counts_from_power_on_until_a_pose_brings_the_mocap_yaw():
    """The estimators count yaw from the heading at power-on (kalman.initialYaw = 0): a
    vehicle standing at 30 deg logs stateEstimate.yaw 0 until the Kalman filter fuses an
    external pose, whose yaw it then takes; a pose from a rigid body defined 90 deg off the
    vehicle's forward brings that error in with it (what the ground's pre-arm check reads
    before it sends any pose)."""
    settings = PlantSettings(backend="vm")
    plant = Plant(settings, [VehicleSpec("cf1", VP, None, (0.0, 0.0, 0.0), math.radians(30.0))])
    state = plant.initial_state(params=rate_mode_params())
    log = FirmwareLog(1, settings.firmware)

    def logged():
        values = log.values(state.z[0], 0, state.t_s, state.hl[0])
        return values["stateEstimate.yaw"], values["stabilizer.yaw"], values["stateEstimate.qz"]

    yaw, stab_yaw, qz = logged()
    assert yaw == pytest.approx(0.0, abs=1e-9) and stab_yaw == pytest.approx(0.0, abs=1e-9)
    assert qz == pytest.approx(0.0, abs=1e-9), "the logged quaternion agrees with the yaw"
    assert log.values(state.z[0], 0, state.t_s)["stateEstimate.yaw"] == pytest.approx(30.0)
    x = plant.true_state(state, "cf1")
    wrong = np.array([0.0, 0.0, math.sin(math.radians(60.0)), math.cos(math.radians(60.0))])
    pose = wire.CrtpPacket(6, 1, struct.pack("<Bfffffff", 8, *x[0:3], *wrong))  # yaw 120 deg
    state, _ = plant.step(state, {"cf1": [pose]}, state.t_s + 0.005)
    assert logged()[0] == pytest.approx(120.0, abs=1e-3)
    kalman_again = wire.CrtpPacket(2, 2, struct.pack("<HB", PARAM_ID["stabilizer.estimator"], 1))
    state, _ = plant.step(state, {"cf1": [kalman_again]}, state.t_s + 0.005)
    assert logged()[0] == pytest.approx(0.0, abs=1e-3), "a new estimator starts from 0"
