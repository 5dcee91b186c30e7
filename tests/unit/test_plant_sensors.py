"""Motion capture, the ground-side velocity estimate, and the radio command link."""

import math

import numpy as np
import pytest

from drivers.radio.setpoint import ThrustCalibration, encode_setpoint
from groundstation.loop.estimator import VelocityEstimator
from models import params
from models.plant.link import CommandChannel
from models.plant.plant import Plant
from models.plant.sensors import MocapSensor
from models.plant.settings import MocapSettings, PlantSettings, RadioSettings
from models.plant.vehicle import VehicleSpec
from models.rotation import quat_multiply_np

STILL = np.r_[0.1, -0.2, 1.0, 0, 0, 0, 0, 0, np.sin(0.2), np.cos(0.2), 0, 0, 0]


def capture_many(settings, seconds, names=("cf1", "cf2"), truth=None, seed=0):
    sensor = MocapSensor(settings, names, seed)
    state = sensor.initial_state()
    truth = np.tile(STILL, (len(names), 1)) if truth is None else truth
    frames = []
    t = 0.0
    while t < seconds:
        t = sensor.next_capture_s(state)
        state = sensor.capture(state, t, truth)
        state, ready = sensor.due(state, t + 1.0)
        frames += ready
    return frames


def test_frames_come_at_the_rate_and_become_available_after_the_latency():
    settings = MocapSettings(rate_hz=120.0, latency_s=0.008)
    sensor = MocapSensor(settings, ["cf1"])
    state = sensor.initial_state()
    truth = STILL[None, :]
    state = sensor.capture(state, 0.05, truth)  # frames 0..6 are due by 50 ms
    assert [f.seq for f in state.pending] == list(range(7))
    state, ready = sensor.due(state, 0.02)
    assert [f.t_s for f in ready] == pytest.approx([0.0, 1 / 120])
    assert all(f.available_s == pytest.approx(f.t_s + 0.008) for f in ready)
    state, ready = sensor.due(state, 0.02)
    assert ready == []
    assert sensor.next_capture_s(state) == pytest.approx(7 / 120)


def test_position_and_attitude_noise_have_the_set_spread():
    settings = MocapSettings(position_noise_m=0.001, attitude_noise_rad=0.01)
    frames = capture_many(settings, 10.0)
    pos = np.array([f.body("cf1").position_m for f in frames])
    assert len(frames) == pytest.approx(1200, abs=2)
    np.testing.assert_allclose(pos.mean(axis=0), STILL[0:3], atol=1e-4)
    np.testing.assert_allclose(pos.std(axis=0), 0.001, rtol=0.1)
    quats = np.array([f.body("cf2").quaternion_xyzw for f in frames])
    inverse = np.r_[-STILL[6:9], STILL[9]]
    err = quat_multiply_np(np.broadcast_to(inverse, quats.shape), quats)
    angle = 2 * np.arctan2(np.linalg.norm(err[:, :3], axis=1), np.abs(err[:, 3]))
    # the angle of a 3-D Gaussian rotation vector: RMS sigma sqrt(3)
    assert np.sqrt(np.mean(angle**2)) == pytest.approx(0.01 * np.sqrt(3), rel=0.1)
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-12)


def test_occluded_bodies_are_missing_from_frames_at_the_dropout_rate():
    frames = capture_many(MocapSettings(dropout_probability=0.2), 10.0)
    missing = sum(f.body("cf1") is None for f in frames) / len(frames)
    assert missing == pytest.approx(0.2, abs=0.04)
    assert all(len(f.bodies) <= 2 for f in frames)


def test_the_same_seed_gives_the_same_frames():
    a = capture_many(MocapSettings(dropout_probability=0.1), 1.0, seed=5)
    b = capture_many(MocapSettings(dropout_probability=0.1), 1.0, seed=5)
    c = capture_many(MocapSettings(dropout_probability=0.1), 1.0, seed=6)
    assert a == b and a != c


def test_velocity_estimate_converges_and_smooths_the_noise():
    rng = np.random.default_rng(1)
    est, raw_est = VelocityEstimator(cutoff_hz=20.0), VelocityEstimator(cutoff_hz=1e6)
    v_true = np.array([0.4, -0.1, 0.05])
    e = r = None
    errs, raw_errs = [], []
    for k in range(600):
        t = k / 120
        p = v_true * t + rng.normal(scale=2e-4, size=3)
        e, r = est.update(e, t, p), raw_est.update(r, t, p)
        if k > 60:
            errs.append(np.subtract(e.velocity_m_s, v_true))
            raw_errs.append(np.subtract(r.velocity_m_s, v_true))
    errs, raw_errs = np.array(errs), np.array(raw_errs)
    np.testing.assert_allclose(errs.mean(axis=0), 0.0, atol=3e-3)
    assert errs.std() < 0.7 * raw_errs.std()


def test_velocity_estimate_handles_duplicates_dropouts_and_gaps():
    est = VelocityEstimator(cutoff_hz=1e6)
    e = est.update(None, 0.0, (0.0, 0.0, 0.0))
    assert e.velocity_m_s == (0.0, 0.0, 0.0)
    e = est.update(e, 0.1, (0.1, 0.0, 0.0))
    assert e.velocity_m_s[0] == pytest.approx(1.0, rel=1e-5)
    assert est.update(e, 0.1, (5.0, 0.0, 0.0)) is e  # a repeated frame changes nothing
    e = est.update(e, 0.3, (0.3, 0.0, 0.0))  # one frame lost: dt = 0.2 s
    assert e.velocity_m_s[0] == pytest.approx(1.0, rel=1e-5)
    assert est.update(e, 2.0, (9.0, 0.0, 0.0)).velocity_m_s == (0.0, 0.0, 0.0)


def test_mocap_of_a_flying_plant_vehicle_matches_its_truth_at_the_frame_time():
    vp, cal = params.crazyflie(), ThrustCalibration("2026.04", 0.18)
    plant = Plant(PlantSettings(backend="vm"), [VehicleSpec("cf1", vp, cal, (0.0, 0.0, 1.0))])
    sensor = MocapSensor(MocapSettings(rate_hz=125.0, position_noise_m=0.0), ["cf1"])
    sp = encode_setpoint(vp.mass_kg * 9.81 * 1.2, (0.0, 0.0, 0.0), cal)
    state, ms = plant.initial_state(airborne=True), sensor.initial_state()
    truths = []
    for _ in range(20):
        state, _ = plant.step(state, {"cf1": sp}, sensor.next_capture_s(ms))
        truths.append(plant.true_state(state, "cf1"))
        ms = sensor.capture(ms, state.t_s, plant.true_states(state))
    ms, frames = sensor.due(ms, 1.0)
    measured = np.array([f.body("cf1").position_m for f in frames])
    np.testing.assert_allclose(measured, np.array(truths)[:, 0:3], atol=1e-12)  # 8 ms grid


def test_command_loss_rate_and_delay_statistics():
    channel = CommandChannel(RadioSettings(latency_s=0.004, jitter_s=0.001, loss_probability=0.05))
    state = channel.initial_state()
    n, arrived = 20000, []
    for k in range(n):
        state = channel.send(state, k * 0.0025, k)
        state, got = channel.deliver(state, k * 0.0025)
        arrived += got
    assert state.sent == n
    assert state.lost / n == pytest.approx(0.05, abs=3 * math.sqrt(0.05 * 0.95 / n))
    state, got = channel.deliver(state, math.inf)
    arrived += got
    assert len(arrived) == n - state.lost == state.delivered
    delay = np.array([a.arrive_s - a.send_s for a in arrived])
    assert delay.min() >= 0.004
    assert delay.mean() == pytest.approx(0.004 + 0.001 * math.sqrt(2 / math.pi), rel=0.02)
    items = [a.item for a in arrived]
    assert items == sorted(items)  # first in, first out


def test_commands_arrive_when_due_and_never_overtake():
    channel = CommandChannel(RadioSettings(latency_s=0.01, jitter_s=0.02, loss_probability=0.0))
    state = channel.initial_state()
    for k in range(50):
        state = channel.send(state, k * 0.001, k)
    t_first = channel.next_arrival_s(state)
    assert t_first >= 0.01
    state, none = channel.deliver(state, t_first - 1e-6)
    assert none == []
    state, got = channel.deliver(state, t_first)
    assert got and got[0].item == 0
    state, rest = channel.deliver(state, 10.0)
    arrivals = [a.arrive_s for a in got + rest]
    assert arrivals == sorted(arrivals) and [a.item for a in got + rest] == list(range(50))
    assert channel.next_arrival_s(state) == math.inf


def test_channel_streams_are_seeded_and_independent():
    settings = RadioSettings(loss_probability=0.5)

    def losses(seed, stream):
        ch = CommandChannel(settings, seed, stream)
        st = ch.initial_state()
        for k in range(64):
            st = ch.send(st, k * 0.01, k)
        st, arrived = ch.deliver(st, 10.0)
        return [a.item for a in arrived]

    assert losses(1, 0) == losses(1, 0)
    assert losses(1, 0) != losses(1, 1) and losses(1, 0) != losses(2, 0)


def test_a_misaligned_body_is_reported_turned_90_degrees_about_its_own_z():
    """STILL stands at yaw 0.4 rad; a body defined with its x axis along the vehicle's left
    reads yaw 0.4 + pi/2, at the same position; the other body is untouched; a name that is
    no body is refused."""
    settings = MocapSettings(attitude_noise_rad=0.0, position_noise_m=0.0, misaligned=("cf2",))
    frame = capture_many(settings, 0.01)[0]
    bodies = {b.name: b for b in frame.bodies}

    def yaw(q):
        qx, qy, qz, qw = q
        return math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))

    assert yaw(bodies["cf1"].quaternion_xyzw) == pytest.approx(0.4)
    assert yaw(bodies["cf2"].quaternion_xyzw) == pytest.approx(0.4 + math.pi / 2)
    assert bodies["cf2"].position_m == bodies["cf1"].position_m
    with pytest.raises(ValueError, match="cf9"):
        MocapSensor(MocapSettings(misaligned=("cf9",)), ["cf1"])
