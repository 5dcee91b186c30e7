"""The link guard's hand-over to the onboard high-level commander (``[radios.<name>]
takeover = "high_level_land"``): a lost controller's vehicles leave the stack as in the
guided descent, then each, once its column is clear, is handed to its firmware to land."""

import numpy as np
import pytest

from groundstation.loop.link_guard import GuardSettings, LinkGuard, Sent

LEVEL = (0.0, 0.0, 0.0, 1.0)
CMD = Sent(0.4, (0.1, 0.0, 0.0), "ok", "track")


def state(x=0.0, z=1.0):
    return np.array([x, 0.0, z, 0.0, 0.0, 0.0, *LEVEL])


def lost_guard(takeover="high_level_land", **kw):
    s = GuardSettings(takeover_s=0.1, takeover=takeover, **kw)
    g = LinkGuard(["top", "low"], s, {"top": 0.0, "low": 0.0}, 0.0, {"top": 0.33, "low": 0.33})
    for v in ("top", "low"):
        g.command_arrived(v, 1.0, 0.33, 0.33)
    g.controller_lost()
    return g


def test_the_lowest_vehicle_is_handed_over_first_the_one_above_waits_for_its_column():
    g = lost_guard()
    top, low = state(z=1.0), state(z=0.8)
    held = g.decide("top", 1.01, None, (1.01, top), [low], "trajectory", "ok")
    assert held.mode == "takeover" and held.landing is None, "someone below: it holds"
    handed = g.decide("low", 1.01, None, (1.01, low), [top], "trajectory", "ok")
    assert handed.mode == "handover"
    assert handed.landing == pytest.approx((0.0, 0.8 / 0.3)), "to its floor at 0.3 m/s"
    assert "onboard high-level commander" in g.vehicles["low"].events[-1]
    # handed over: nothing more for it, whatever arrives (a setpoint would take it back)
    for t in (1.02, 1.5, 3.0):
        assert g.decide("low", t, CMD, (t, low), [top], "trajectory", "ok") is None
    assert g.decide("low", 9.0, None, None, [], "done", "ok") is None
    # the one above still holds while the one below is in its column
    g.decide("top", 1.5, None, (1.5, top), [state(z=0.4)], "trajectory", "ok")
    assert g.vehicles["top"].latched == "takeover"
    out = g.decide("top", 2.0, None, (2.0, top), [state(x=0.5, z=0.0)], "trajectory", "ok")
    assert out.mode == "handover" and out.landing == pytest.approx((0.0, 1.0 / 0.3))


def test_guided_takeover_sinks_itself_and_never_hands_over():
    g = lost_guard(takeover="guided")
    out = [g.decide("low", t, None, (t, state(z=0.8)), [], "trajectory", "ok")
           for t in (1.01, 1.5)]  # fmt: skip
    assert [o.mode for o in out] == ["takeover", "takeover"] and out[-1].thrust_n > 0.0
    assert g.vehicles["low"].z_ref_m < 0.8, "it sinks under the link's own control"


def test_a_short_hand_over_lasts_at_least_its_minimum():
    g = lost_guard()
    out = g.decide("low", 1.01, None, (1.01, state(z=0.15)), [], "trajectory", "ok")
    assert out.mode == "handover" and out.landing == pytest.approx((0.0, 1.0))


def test_without_a_fresh_state_the_guard_descends_blind_and_does_not_hand_over():
    g = lost_guard(blind_window_s=0.5)
    stale = (0.5, state(z=0.8))  # older than state_stale_s
    assert g.decide("low", 1.2, None, stale, [], "trajectory", "ok").mode == "blind"
    assert g.decide("low", 1.8, None, stale, [], "trajectory", "ok").mode == "cut"


def test_a_cut_of_a_handed_over_vehicle_is_one_emergency_stop():
    g = lost_guard()
    g.decide("low", 1.01, None, (1.01, state(z=0.8)), [], "trajectory", "ok")
    assert g.decide("low", 1.1, None, (1.1, state(z=0.7)), [], "trajectory", None) is None, (
        "no fresh verdict is no cut: the firmware's landing goes on"
    )
    stop = g.decide("low", 1.2, None, (1.2, state(z=0.6)), [], "trajectory", "cut")
    assert stop.mode == "estop" and "emergency stop" in g.vehicles["low"].events[-1]
    assert g.decide("low", 1.3, None, (1.3, state(z=0.6)), [], "trajectory", "cut") is None
