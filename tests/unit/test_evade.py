"""The supervisor's ``evade``: a landing whose sideways move out of the column is fast (the
column of a cut or lost vehicle), from the start or from where a slower landing has got to."""

import numpy as np
import pytest

from groundstation.loop.descent import EVADE_SPEED_M_S, LandingReference
from groundstation.loop.modes import control_mode
from tests.unit.test_loop import loop, obs  # noqa: F401  (loop: a fixture)


def test_an_evading_landing_leaves_at_the_evasion_speed_then_descends_as_before():
    slow = LandingReference(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.5]), 0.0, 10.0)
    fast = LandingReference(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.5]), 0.0, 10.0,
                            leave_speed_m_s=EVADE_SPEED_M_S)  # fmt: skip
    t = np.linspace(10.0, 13.0, 3001)
    assert np.max(fast.sample(t)[:, 4]) == pytest.approx(EVADE_SPEED_M_S, rel=0.02)
    assert fast.leave_s == pytest.approx(slow.leave_s * slow.speed_m_s / EVADE_SPEED_M_S)
    assert fast.sample(np.array([10.5]))[0, 1] > 0.25 > 0.05 > slow.sample(np.array([10.5]))[0, 1]
    assert fast.descend_s == slow.descend_s


def test_evade_turns_the_rest_of_a_slow_leave_fast_and_keeps_its_end():
    slow = LandingReference(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.5]), 0.0, 10.0)
    at = np.array([0.0, 0.05, 1.0])
    fast = slow.evade(at, 10.6)
    assert fast.evading and fast.left_at_s < slow.left_at_s
    end = fast.sample(np.array([fast.left_at_s + 1.0]))[0, :3]
    assert end == pytest.approx([0.0, 0.5, 1.0])
    assert fast.evade(at, 10.7) is fast
    assert slow.evade(at, slow.left_at_s + 0.1) is slow, "already out of the stack"


def test_the_loop_evades_on_the_action_and_speeds_up_a_landing_in_progress(loop):  # noqa: F811
    assert control_mode("trajectory", True, "evade", "land") == "descend"
    lp, ctrl, _ = loop
    below = [obs(z=1.0).x]  # in its column
    lp.tick(10.0, obs(z=1.2), below, "trajectory", 5.0, True, "land")
    slow_end = lp.landing.left_at_s
    lp.tick(10.2, obs(z=1.2, t_s=10.2), below, "abort", 5.0, True, "evade")
    assert lp.landing.evading and lp.landing.left_at_s < slow_end - 1.0
    ref = ctrl.calls[-1][1]
    assert ref[-1, 0] > ref[0, 0] and np.allclose(ref[:, 2], 1.2), "sideways, at its height"
