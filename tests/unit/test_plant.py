"""The simulated world: dynamics, onboard firmware semantics, events, determinism."""

import dataclasses
import math

import numpy as np
import pytest

from drivers.radio.setpoint import Setpoint, ThrustCalibration, encode_setpoint
from models import params
from models.plant.compiled import compiler_available
from models.plant.plant import Plant
from models.plant.settings import PlantSettings
from models.plant.vehicle import VehicleSpec
from models.rotation import tilt_angle_np

VP = params.crazyflie()
CAL = ThrustCalibration("2026.04", 0.18)
WEIGHT = VP.mass_kg * params.environment().gravity_m_s2


def make_plant(positions, settings=None, vp=VP):
    settings = settings or PlantSettings(backend="vm")
    specs = [VehicleSpec(f"cf{i + 1}", vp, CAL, tuple(p)) for i, p in enumerate(positions)]
    return Plant(settings, specs)


def fly(plant, state, setpoint, duration, period=0.0025):
    """Send ``setpoint`` (Setpoint, or callable t -> Setpoint, or None) to every vehicle.

    Steps end on the 1 ms physics grid, so a 2.5 ms period alternates 2 and 3 ms steps.
    """
    events, trace = [], []
    t_end = state.t_s + duration
    while state.t_s < t_end - 1e-9:
        sp = setpoint(state.t_s) if callable(setpoint) else setpoint
        sps = {} if sp is None else {name: sp for name in plant.names}
        state, ev = plant.step(state, sps, min(state.t_s + period, t_end))
        events += ev
        trace.append(plant.true_states(state))
    return state, events, np.array(trace)


def hover(rates=(0.0, 0.0, 0.0), thrust=WEIGHT):
    return encode_setpoint(thrust, rates, CAL)


@pytest.fixture(scope="module")
def single():
    return make_plant([(0.0, 0.0, 1.0)])


def test_hover_setpoint_holds_a_single_vehicle_in_place(single):
    state, events, trace = fly(single, single.initial_state(airborne=True), hover(), 1.0)
    assert events == []
    drift = np.abs(trace[:, 0, 0:3] - [0.0, 0.0, 1.0]).max()
    assert drift < 2e-3  # thrust counts quantise the hover thrust to ~1e-5 N
    assert tilt_angle_np(trace[:, 0, 6:10]).max() < 1e-6
    np.testing.assert_allclose(single.rotor_thrusts(state).sum(), WEIGHT, rtol=1e-3)


def test_thrust_saturates_at_the_clamped_command(single):
    state, _, _ = fly(single, single.initial_state(airborne=True), Setpoint(0, 0, 0, 65535), 0.4)
    top = 4 * 0.18 * 60000 / 65535  # the 60000-count clamp
    assert single.rotor_thrusts(state).sum() == pytest.approx(top, rel=1e-3)
    before = state.z[0, 5]
    state, _ = single.step(state, {}, state.t_s + 0.01)
    acc = (state.z[0, 5] - before) / 0.01
    drag = 0.008 * state.z[0, 5] / VP.mass_kg  # default body drag along z
    assert acc == pytest.approx(top / VP.mass_kg - 9.81 - drag, rel=0.01)


def test_rotor_limits_bind_when_a_torque_is_demanded_at_full_thrust(single):
    sp = encode_setpoint(0.64, (20.0, 0.0, 0.0), CAL)
    state = single.initial_state(airborne=True)
    for _ in range(40):
        state, _ = single.step(state, {"cf1": sp}, state.t_s + 0.001)
        rotors = single.rotor_thrusts(state)[0]
        assert rotors.max() <= 0.18 + 1e-12 and rotors.min() >= 0.0
    cmd = single.rotor_commands(state)[0]
    np.testing.assert_allclose(cmd, [0.0, 0.0, 0.18, 0.18], atol=1e-12)  # left side saturated
    assert cmd.sum() < 0.64  # the mixer gave up collective thrust for the torque


def test_the_physical_rotor_limit_caps_thrust_below_the_calibration():
    weak = dataclasses.replace(VP, max_thrust_per_motor_n=0.15)
    plant = make_plant([(0.0, 0.0, 1.0)], vp=weak)
    state, _, _ = fly(plant, plant.initial_state(airborne=True), Setpoint(0, 0, 0, 60000), 0.4)
    assert plant.rotor_thrusts(state).max() <= 0.15 + 1e-12


def test_rate_step_is_tracked_with_a_realistic_lag(single):
    state = single.initial_state(airborne=True)
    sp = hover((1.0, 0.0, 0.0))
    rates = []
    for _ in range(200):
        state, _ = single.step(state, {"cf1": sp}, state.t_s + 0.001)
        rates.append(single.true_state(state, "cf1")[10])
    rates = np.array(rates)
    t = np.arange(1, 201) * 1e-3
    rise = t[np.argmax(rates >= 0.9)] - t[np.argmax(rates >= 0.1)]
    assert 0.015 < rise < 0.045
    assert rates[4] < 0.3  # nothing is instantaneous
    assert rates.max() < 1.25  # overshoot bounded
    assert abs(rates[-1] - 1.0) < 0.05


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_a_positive_body_rate_command_rotates_positively_about_that_body_axis(single, axis):
    rates = [0.0, 0.0, 0.0]
    rates[axis] = 1.0
    duration = 0.3 if axis == 2 else 0.1  # yaw goes through the yaw-angle loop, slower
    state, _, trace = fly(
        single, single.initial_state(airborne=True), hover(tuple(rates)), duration
    )
    x = trace[-1, 0]
    assert x[10 + axis] > 0.3  # body rate about that axis
    assert x[6 + axis] > 0.005  # quaternion vector part: rotated about +axis
    others = [k for k in range(3) if k != axis]
    assert np.abs(x[10 + np.array(others)]).max() < 0.05


def test_yaw_rate_is_integrated_into_a_yaw_setpoint(single):
    state, _, trace = fly(single, single.initial_state(airborne=True), hover((0, 0, 1.0)), 1.5)
    q = trace[-1, 0, 6:10]
    yaw = math.atan2(2 * (q[3] * q[2] + q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))
    assert 1.1 < yaw < 1.55  # commanded 1.5 rad; the yaw loop lags behind the ramp


def test_thrust_is_locked_until_a_zero_thrust_setpoint_arrives():
    plant = make_plant([(0.0, 0.0, 0.0)])
    state = plant.initial_state()
    state, events, trace = fly(plant, state, hover(thrust=0.45), 0.5)
    assert plant.rotor_thrusts(state).max() == 0.0 and trace[:, 0, 2].max() == 0.0
    assert [e.kind for e in events] == ["thrust_locked"]  # reported once, not per packet
    state, _, _ = fly(plant, state, Setpoint(0.0, 0.0, 0.0, 0), 0.01)
    state, events, trace = fly(plant, state, hover(thrust=0.45), 0.5)
    assert trace[-1, 0, 2] > 0.2 and events == []  # took off


def test_a_zero_thrust_packet_unlocks_even_if_another_arrives_before_the_next_tick():
    plant = make_plant([(0.0, 0.0, 0.0)])
    state = plant.initial_state()
    state, _ = plant.step(state, {"cf1": Setpoint(0.0, 0.0, 0.0, 0)}, state.t_s)
    state, events = plant.step(state, {"cf1": hover(thrust=0.45)}, 0.3)
    assert events == [] and plant.firmware_mode(state, "cf1") == "rate"
    assert plant.true_state(state, "cf1")[2] > 0.05


def test_watchdog_levels_then_cuts_the_motors_and_relocks_thrust(single):
    state = single.initial_state(airborne=True)
    state, _, _ = fly(single, state, hover((0.5, 0.0, 0.0)), 0.1)  # leave it tilted
    state, events, trace = fly(single, state, None, 0.45)
    assert events == [] and single.firmware_mode(state, "cf1") == "rate"
    state, events, trace = fly(single, state, None, 1.0)
    assert [e.kind for e in events] == ["watchdog_level"]
    assert events[0].t_s == pytest.approx(0.1 + 0.5, abs=0.003)
    assert tilt_angle_np(trace[-1, 0, 6:10]) < math.radians(2)  # levelled
    assert single.rotor_thrusts(state).sum() > 0.9 * WEIGHT  # thrust kept while levelling
    state, events, _ = fly(single, state, None, 0.6)
    assert [e.kind for e in events] == ["watchdog_off"]
    assert single.rotor_commands(state).max() == 0.0
    state, _, _ = fly(single, state, hover(), 0.05)
    assert single.firmware_mode(state, "cf1") == "off"  # locked again
    state, _, _ = fly(single, state, Setpoint(0.0, 0.0, 0.0, 0), 0.005)
    state, _, _ = fly(single, state, hover(), 0.05)
    assert single.firmware_mode(state, "cf1") == "rate"


def test_a_setpoint_after_levelling_clears_the_watchdog(single):
    state = single.initial_state(airborne=True)
    state, events, _ = fly(single, state, None, 0.6)
    state, more, _ = fly(single, state, hover(), 0.01)
    assert [e.kind for e in events + more] == ["watchdog_level", "watchdog_cleared"]


@pytest.mark.parametrize(
    ("bad", "kind"),
    [
        (Setpoint(float("nan"), 0.0, 0.0, 30000), "nan_command"),
        (Setpoint(0.0, float("inf"), 0.0, 30000), "nan_command"),
        (Setpoint(0.0, 0.0, 5000.0, 30000), "bad_command"),
        (Setpoint(0.0, 0.0, 0.0, 70000), "bad_command"),
        (Setpoint(0.0, 0.0, 0.0, -1), "bad_command"),
        (Setpoint(0.0, 0.0, 0.0, 30000.5), "bad_command"),
    ],
)
def test_bad_commands_are_reported_and_the_previous_setpoint_kept(single, bad, kind):
    state, _, _ = fly(single, single.initial_state(airborne=True), hover(), 0.1)
    before = single.true_state(state, "cf1")
    state, events = single.step(state, {"cf1": bad}, state.t_s + 0.2)
    assert [e.kind for e in events] == [kind] and events[0].vehicle == "cf1"
    after = single.true_state(state, "cf1")
    assert np.isfinite(state.z).all()
    assert np.abs(after[0:3] - before[0:3]).max() < 1e-3  # still hovering on the old setpoint


def test_a_falling_vehicle_is_stopped_by_the_floor_and_reported():
    plant = make_plant([(0.0, 0.0, 0.3)])
    state = plant.initial_state(airborne=True)
    state, events, trace = fly(plant, state, Setpoint(0.0, 0.0, 0.0, 0), 0.5)
    assert [e.kind for e in events] == ["below_floor"]
    speed = float(events[0].detail.split(" at ")[1].split()[0])
    assert speed == pytest.approx(math.sqrt(2 * 9.81 * 0.3), rel=0.05)
    assert trace[:, 0, 2].min() == 0.0 and trace[-1, 0, 2] == 0.0
    np.testing.assert_array_equal(trace[-1, 0, 3:6], 0.0)


def test_a_gentle_landing_is_a_touchdown_not_a_crash():
    plant = make_plant([(0.0, 0.0, 0.05)])
    state = plant.initial_state(airborne=True)
    state, events, trace = fly(plant, state, hover(thrust=0.8 * WEIGHT), 0.5)
    assert [e.kind for e in events] == ["touchdown"]
    assert trace[-1, 0, 2] == 0.0


def test_bodies_closer_than_their_radius_are_a_collision():
    plant = make_plant([(0.0, 0.0, 1.0), (0.04, 0.0, 1.0), (1.0, 0.0, 1.0)])
    state, events, _ = fly(plant, plant.initial_state(airborne=True), hover(), 0.05)
    collisions = [e for e in events if e.kind == "collision"]
    assert len(collisions) == 1  # reported once, when it starts
    assert "cf1 and cf2" in collisions[0].detail


def test_tumbling_cuts_the_motors_for_good(single):
    state = single.initial_state(airborne=True)
    state, events, _ = fly(single, state, hover((8.0, 0.0, 0.0)), 0.6)
    assert "tumble" in [e.kind for e in events]
    state, _, _ = fly(single, state, Setpoint(0.0, 0.0, 0.0, 0), 0.01)
    state, _, _ = fly(single, state, hover(), 0.2)
    assert single.rotor_commands(state).max() == 0.0
    assert single.firmware_mode(state, "cf1") == "off"
    assert np.isfinite(state.z).all()


def test_runs_are_bit_for_bit_deterministic_and_the_seed_matters():
    positions = [(0.0, 0.0, 1.2), (0.02, 0.0, 1.0), (0.0, 0.01, 0.8)]

    def run(seed):
        plant = make_plant(positions, PlantSettings(backend="vm", seed=seed))
        state, _, trace = fly(plant, plant.initial_state(airborne=True), hover(), 0.3)
        return trace, state

    a, sa = run(1)
    b, sb = run(1)
    c, _ = run(2)
    assert np.array_equal(a, b) and np.array_equal(sa.gusts, sb.gusts)
    assert not np.array_equal(a, c)


def test_step_is_pure_the_input_state_is_untouched(single):
    state = single.initial_state(airborne=True)
    z = state.z.copy()
    single.step(state, {"cf1": hover((1.0, 0, 0))}, 0.05)
    assert np.array_equal(state.z, z)
    again, _ = single.step(state, {"cf1": hover((1.0, 0, 0))}, 0.05)
    first, _ = single.step(state, {"cf1": hover((1.0, 0, 0))}, 0.05)
    assert np.array_equal(again.z, first.z)
    with pytest.raises(ValueError):
        single.step(again, {}, 0.01)


@pytest.mark.slow
@pytest.mark.skipif(not compiler_available(), reason="no C compiler for the jit backend")
def test_the_compiled_c_backend_matches_the_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    positions = [(0.0, 0.0, 1.2), (0.03, 0.0, 1.0)]
    traces = []
    for backend in ("vm", "jit"):
        plant = make_plant(positions, PlantSettings(backend=backend, seed=4))
        _, events, trace = fly(plant, plant.initial_state(airborne=True), hover((0.2, 0, 0)), 0.3)
        traces.append(trace)
    np.testing.assert_allclose(traces[0], traces[1], rtol=1e-9, atol=1e-12)
    assert list(tmp_path.rglob("*.so"))  # the library landed in the cache
