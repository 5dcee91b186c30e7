"""The mocap process's pure pieces: bodies to vehicles through the one estimator and its gate,
occlusion, and the health window (frame rate, occluded fraction)."""

import math

import pytest

from drivers.mocap.base import body_from_xyzw
from groundstation.config import load_config
from groundstation.processes import mocap
from groundstation.safety import mocap_health as mh

UP = (0.0, 0.0, 0.0, 1.0)
DT = 1.0 / 120.0


def frame(**bodies):
    return {name: body_from_xyzw(name, p, q) for name, (p, q) in bodies.items()}


def test_velocity_occlusion_and_the_scalar_first_conversion():
    est = mocap.StateEstimator({"cf1": "body1", "cf2": "body2"}, cutoff_hz=1000.0)
    assert est.frame(frame(body1=((0, 0, 1), UP), body2=((0, 0, 0.8), UP)), 0.0)
    half = math.radians(3.0) / 2
    yaw = (0.0, 0.0, math.sin(half), math.cos(half))
    out = {r[0]: r for r in est.frame(frame(body1=((0.01, 0, 1), yaw)), 0.01)}
    assert out["cf1"][2][0] == pytest.approx(1.0, rel=0.02) and out["cf1"][4] is True
    assert out["cf1"][3] == pytest.approx(yaw)
    assert out["cf2"][4] is False and out["cf2"][1] == (0.0, 0.0, 0.8)
    assert est.missing == ["cf2"]


def test_a_swapped_pair_is_published_unseen_counted_and_reported_once():
    est = mocap.StateEstimator({"cf2": "b2", "cf3": "b3"}, cutoff_hz=20.0)
    est.frame(frame(b2=((0, 0, 1.0), UP), b3=((0, 0, 0.8), UP)), 0.0)
    swapped = frame(b2=((0, 0, 0.8), UP), b3=((0, 0, 1.0), UP))
    rows = {r[0]: r for r in est.frame(swapped, DT)}
    assert rows["cf2"][4] is False and rows["cf3"][4] is False
    assert rows["cf2"][1] == (0.0, 0.0, 1.0)  # the last estimate, not the swapped pose
    assert sorted(e[0] for e in est.events) == ["mocap_swap", "mocap_swap"]
    est.frame(swapped, 2 * DT)
    assert est.events == [] and est.rejected() == (2, 2)


def test_a_flipped_body_is_rejected():
    est = mocap.StateEstimator({"cf1": "b1"}, cutoff_hz=20.0)
    est.frame(frame(b1=((0, 0, 1.0), UP)), 0.0)
    rows = est.frame(frame(b1=((0, 0, 1.0), (0.0, 0.0, 1.0, 0.0))), DT)
    assert rows[0][4] is False and est.events[0][0] == "mocap_flip"


def test_the_estimator_takes_the_gate_from_the_config():
    cfg = load_config("config/tight_istack.toml")
    s = mocap.estimator_settings(cfg)
    assert s.cutoff_hz == cfg.plant.mocap.velocity_cutoff_hz
    assert s.max_speed_m_s == cfg.mocap.gate.max_speed_m_s and s.future_s == 0.05


def test_the_health_window_measures_rate_and_occlusion():
    w = mh.FrameWindow(1.0)
    t = 0.0
    for k in range(240):  # 2 s at 120 Hz, cf2 missing in every 4th frame
        t = k * DT
        w = mh.record(w, t, 1, ["cf2"] if k % 4 == 0 else [])
    assert mh.frame_rate_hz(w, t) == pytest.approx(120.0, rel=1e-6)
    assert mh.occluded_fraction(w, t, "cf2") == pytest.approx(0.25, abs=0.01)
    assert mh.occluded_fraction(w, t, "cf1") == 0.0
    assert len(w.records) == 120  # only the last second is kept
    msg = mh.health_message(w, t, 0, "mock", ("cf1", "cf2"), (0, 3))
    assert msg.frame_rate_hz == pytest.approx(120.0) and msg.rejected == (0, 3)
    assert msg.occluded_fraction[1] == pytest.approx(0.25, abs=0.01)


def test_skipped_frames_count_in_the_rate_and_silence_means_no_rate():
    w = mh.FrameWindow(1.0)
    for k in range(30):  # a slow reader: each handed-over frame stands for 4
        w = mh.record(w, k * 4 * DT, 4, [])
    assert mh.frame_rate_hz(w, 29 * 4 * DT) == pytest.approx(120.0, rel=1e-6)
    assert math.isnan(mh.frame_rate_hz(w, 10.0))  # nothing in the last second
    assert math.isnan(mh.frame_rate_hz(mh.FrameWindow(), 0.0))
