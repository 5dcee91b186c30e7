"""The one mocap estimator (groundstation.loop.estimator): velocity filter and outlier gate."""

import math

import numpy as np
import pytest

from groundstation.loop import estimator as est

S = est.EstimatorSettings(cutoff_hz=20.0)
UP = (0.0, 0.0, 0.0, 1.0)
DT = 1.0 / 120.0


def yawed(rad):
    return (0.0, 0.0, math.sin(rad / 2), math.cos(rad / 2))


def fly(settings, poses, t0=0.0, others=()):
    """Feed (position, quaternion) poses at 120 Hz; the updates in order."""
    track, out = None, []
    for k, (p, q) in enumerate(poses):
        u = est.update(settings, track, t0 + k * DT, p, q, others)
        track = u.track
        out.append(u)
    return out


def test_velocity_converges_to_the_true_velocity_and_smooths_noise():
    rng = np.random.default_rng(3)
    v_true = np.array([0.5, -0.2, 0.1])
    raw = est.EstimatorSettings(cutoff_hz=1e6)
    poses = [(v_true * k * DT + rng.normal(scale=2e-4, size=3), UP) for k in range(600)]
    filtered = [u.track.velocity_m_s for u in fly(S, poses)][60:]
    unfiltered = [u.track.velocity_m_s for u in fly(raw, poses)][60:]
    err = np.array(filtered) - v_true
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=3e-3)
    assert err.std() < 0.7 * (np.array(unfiltered) - v_true).std()


def test_first_pose_and_a_long_gap_give_zero_velocity_and_a_repeat_changes_nothing():
    raw = est.EstimatorSettings(cutoff_hz=1e6)
    u = est.update(raw, None, 0.0, (0.0, 0.0, 1.0), UP)
    assert u.accepted and u.track.velocity_m_s == (0.0, 0.0, 0.0)
    u = est.update(raw, u.track, 0.1, (0.1, 0.0, 1.0), UP)
    assert u.track.velocity_m_s[0] == pytest.approx(1.0, rel=1e-4)
    again = est.update(raw, u.track, 0.1, (0.5, 0.0, 1.0), UP)
    assert not again.accepted and again.track is u.track
    late = est.update(raw, u.track, 0.1 + raw.max_gap_s + 0.01, (0.3, 0.0, 1.0), UP)
    assert late.accepted and late.track.velocity_m_s == (0.0, 0.0, 0.0)


def test_a_jump_no_vehicle_can_fly_is_rejected_and_counted():
    poses = [((0.0, 0.0, 1.0), UP)] * 10 + [((0.0, 0.0, 1.3), UP)]
    last = fly(S, poses)[-1]
    assert not last.accepted and last.reason == "jump"
    assert last.track.rejected == 1 and last.track.position_m == (0.0, 0.0, 1.0)


def test_fast_but_flyable_motion_passes_the_gate():
    # 3 m/s and braking at 15 m/s^2: hard, but a Crazyflie can
    poses, p, v = [], np.array([0.0, 0.0, 1.0]), np.array([3.0, 0.0, 0.0])
    for _ in range(40):
        poses.append((p.copy(), UP))
        v = v + np.array([-15.0, 0.0, 0.0]) * DT
        p = p + v * DT
    assert all(u.accepted for u in fly(S, poses))


def test_a_swap_onto_another_vehicle_and_a_flip_are_named():
    below = (0.0, 0.0, 0.8)
    swap = fly(S, [((0.0, 0.0, 1.0), UP)] * 5 + [(below, UP)], others=[below])[-1]
    assert not swap.accepted and swap.reason == "swap"
    flip = fly(S, [((0.0, 0.0, 1.0), UP)] * 5 + [((0.0, 0.0, 1.0), yawed(math.pi))])[-1]
    assert not flip.accepted and flip.reason == "flip"
    turn = fly(S, [((0.0, 0.0, 1.0), yawed(0.1 * k)) for k in range(10)])  # 12 rad/s yaw
    assert all(u.accepted for u in turn)


def test_a_persistent_jump_is_never_taken_while_it_lasts_and_the_true_pose_is_taken_back():
    """0.5 m up for 1 s: flyable by the envelope's growth after 0.16 s (0.5 x 40 m/s^2 x t^2),
    but the refused poses form a track of their own that every new pose fits better, so the
    vehicle stays unseen; the first true pose after it is nearer the estimate and taken."""
    home, up = (0.0, 0.0, 1.0), (0.0, 0.0, 1.5)
    n_bad = round(1.0 / DT)
    ups = fly(S, [(home, UP)] * 5 + [(up, UP)] * n_bad + [(home, UP)] * 3)
    bad = ups[5 : 5 + n_bad]
    assert not any(u.accepted for u in bad) and {u.reason for u in bad} == {"jump"}
    assert bad[-1].track.position_m == home and bad[-1].track.rejected == n_bad
    assert 0.5 * S.max_accel_m_s2 * (n_bad * DT) ** 2 > 10 * 0.5  # the envelope alone: taken
    back = ups[5 + n_bad]
    assert back.accepted and back.track.position_m == home and back.track.reacquired == 0
    assert back.track.candidate is None and math.isnan(back.track.rejected_since_s)
    assert all(u.accepted for u in ups[5 + n_bad :])


def test_a_wrong_estimate_is_not_replaced_while_poses_come_but_after_a_gap():
    """6 m away: no flyable move; refused as long as the poses keep coming (the ground cannot
    tell a wrong estimate from an offset body), a fresh track after a gap of max_gap_s."""
    away = (6.0, 0.0, 1.0)
    n_bad = 3 * round(S.max_gap_s / DT)
    ups = fly(S, [((0.0, 0.0, 1.0), UP)] * 5 + [(away, UP)] * n_bad)
    assert not any(u.accepted for u in ups[5:])
    after = est.update(S, ups[-1].track, (4 + n_bad) * DT + S.max_gap_s + 0.01, away, UP)
    assert after.accepted and after.track.position_m == away
    assert after.track.velocity_m_s == (0.0, 0.0, 0.0) and after.track.reacquired == 1


def test_a_50ms_glitch_is_refused_counted_and_the_track_goes_on():
    home = (0.0, 0.0, 1.0)
    ups = fly(S, [(home, UP)] * 5 + [((0.0, 0.0, 1.5), UP)] * 6 + [(home, UP)] * 5)
    assert [u.accepted for u in ups[5:11]] == [False] * 6
    assert all(u.accepted for u in ups[11:]) and ups[-1].track.rejected == 6
    assert max(abs(c) for c in ups[-1].track.velocity_m_s) < 0.05


def test_a_small_glitch_ends_too():
    """5 cm for 3 frames: still refused (over the one-frame envelope) and taken back."""
    home = (0.0, 0.0, 1.0)
    ups = fly(S, [(home, UP)] * 5 + [((0.0, 0.0, 1.05), UP)] * 3 + [(home, UP)] * 3)
    assert [u.accepted for u in ups[5:]] == [False] * 3 + [True] * 3


def test_a_tumble_faster_than_the_gyro_is_refused_as_flips_for_as_long_as_it_turns():
    """60 rad/s about x for 0.3 s: refused as flips all along (the flip envelope lets any
    attitude through after 0.09 s; the refused poses' track fits every pose better)."""
    rolled = [((0.0, 0.0, 1.0), (math.sin(30.0 * k * DT), 0.0, 0.0, math.cos(30.0 * k * DT)))
              for k in range(1, round(0.3 / DT))]  # fmt: skip
    ups = fly(S, [((0.0, 0.0, 1.0), UP)] * 5 + rolled)
    assert not any(u.accepted for u in ups[5:])
    assert ups[5].reason == "flip" and {u.reason for u in ups[5:]} <= {"flip", "jump"}
    assert ups[-1].track.quaternion_xyzw == UP


def test_bad_input_is_refused_and_never_breaks_the_track():
    track = fly(S, [((0.0, 0.0, 1.0), UP)] * 5)[-1].track
    t = 5 * DT
    for p, q in [((math.nan, 0.0, 1.0), UP), ((0.0, math.inf, 1.0), UP),
                 ((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0)), ((0.0, 0.0, 1.0), (math.nan,) * 4)]:
        u = est.update(S, track, t, p, q)
        assert not u.accepted and u.reason == "bad", (p, q)
        assert u.track.position_m == track.position_m and u.track.rejected == track.rejected + 1
    assert not est.update(S, None, 0.0, (0.0, 0.0, 1.0), (0.0,) * 4).accepted
    nan_t = est.update(S, track, math.nan, (0.0, 0.0, 1.0), UP)
    assert not nan_t.accepted and nan_t.reason == "bad"
    # from the future: refused; the true poses after it are still taken
    ahead = est.update(S, track, t + 5.0, (0.0, 0.0, 1.0), UP, now_s=t)
    assert not ahead.accepted and ahead.reason == "bad" and "ahead" in ahead.detail
    assert est.update(S, ahead.track, t + DT, (0.0, 0.0, 1.0), UP, now_s=t + DT).accepted
    # not after the last pose (repeated or reordered): refused, not counted
    for stamp in (4 * DT, track.t_s):
        old = est.update(S, track, stamp, (0.0, 0.0, 1.0), UP)
        assert not old.accepted and old.track is track
    # a non-unit quaternion is normalised
    u = est.update(S, track, t, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 2.0))
    assert u.accepted and u.track.quaternion_xyzw == UP


def test_a_persistent_swap_is_never_reacquired():
    """A pose on another vehicle's last position stays refused however long it lasts (a
    track restarted on it would fly the vehicle on the other's state), and after a gap too;
    the first pose off the other vehicle is taken again."""
    below = (0.0, 0.0, 0.8)
    n_bad = 3 * round(S.max_gap_s / DT)
    poses = [((0.0, 0.0, 1.0), UP)] * 5 + [(below, UP)] * n_bad
    ups = fly(S, poses, others=[below])
    assert not any(u.accepted for u in ups[5:]) and all(u.reason == "swap" for u in ups[5:])
    gap = est.update(S, ups[-1].track, (5 + n_bad) * DT + S.max_gap_s, below, UP, [below])
    assert not gap.accepted and gap.reason == "swap"
    back = est.update(S, gap.track, (6 + n_bad) * DT + S.max_gap_s, (0.0, 0.0, 1.0), UP)
    assert back.accepted and back.track.position_m == (0.0, 0.0, 1.0)


def test_a_swapped_body_moving_off_the_others_last_position_stays_refused():
    """The other vehicle sinks away from where it was last accepted (it is unseen too): the
    swapped pose leaves the swap radius, but stays nearer the other's last position than
    this vehicle's own, so it is never reacquired."""
    mine, theirs = (0.0, 0.0, 1.0), (0.0, 0.0, 0.7)
    n_bad = 3 * round(S.max_gap_s / DT)
    sinking = [((0.0, 0.0, 0.7 - 0.3 * DT * k), UP) for k in range(n_bad)]
    ups = fly(S, [(mine, UP)] * 5 + sinking, others=[theirs])
    assert not any(u.accepted for u in ups[5:]) and all(u.reason == "swap" for u in ups[5:])
    assert math.dist(ups[-1].track.position_m, mine) == 0.0  # the estimate stays its own
    assert 0.7 - sinking[-1][0][2] > 5 * S.swap_radius_m  # far outside the swap radius


def test_the_jump_envelope_grows_with_the_time_since_the_last_pose():
    # 0.3 m is not flyable in one frame, but is in 0.2 s (0.5 x 40 m/s^2 x 0.2^2 = 0.8 m)
    track = est.update(S, None, 0.0, (0.0, 0.0, 1.0), UP).track
    assert not est.update(S, track, DT, (0.3, 0.0, 1.0), UP).accepted
    assert est.update(S, track, 0.2, (0.3, 0.0, 1.0), UP).accepted


def test_rotation_angle():
    assert est.rotation_angle_rad(UP, UP) == 0.0
    assert est.rotation_angle_rad(UP, yawed(0.3)) == pytest.approx(0.3)
    assert est.rotation_angle_rad(UP, tuple(-c for c in yawed(0.3))) == pytest.approx(0.3)


def test_the_old_velocity_estimator_api_is_re_exported_for_the_simulator():
    from groundstation.loop.estimator import VelocityEstimator

    e = VelocityEstimator(cutoff_hz=1e6)
    a = e.update(None, 0.0, (0.0, 0.0, 0.0))
    b = e.update(a, 0.01, (5.0, 0.0, 0.0))  # no gate in the old API
    assert b.velocity_m_s[0] == pytest.approx(500.0, rel=1e-4)
    assert e.update(b, 0.01, (9.0, 0.0, 0.0)) is b
