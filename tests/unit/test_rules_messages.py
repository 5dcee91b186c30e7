"""The supervisor's message fields: per-vehicle verdict actions, link stats, mocap health."""

import dataclasses
import math

import pytest

from groundstation import codec
from groundstation import messages as m
from groundstation.bus import topics


def verdict(level="land", vehicles=("cf1", "cf2"), actions=("land", "ok"), **kw):
    return m.Verdict(t_s=1.0, seq=0, level=level, reasons=("x",), valid_for_s=0.1,
                     vehicles=vehicles, actions=actions, **kw)  # fmt: skip


def test_action_for_a_listed_vehicle_and_the_level_implied_for_others():
    v = verdict()
    assert v.action_for("cf1") == "land" and v.action_for("cf2") == "ok"
    assert v.action_for("cf9") == "land"
    assert verdict("stop", (), ()).action_for("cf1") == "cut"
    assert verdict("warn", (), ()).action_for("cf1") == "warn"
    assert verdict("ok", (), ()).action_for("cf1") == "ok"


def test_old_style_verdicts_still_build_and_round_trip():
    v = m.Verdict(t_s=0.0, seq=0, level="ok", reasons=(), valid_for_s=0.1)
    assert v.vehicles == () and v.actions == () and v.action_for("cf1") == "ok"
    back = codec.decode(codec.encode(verdict()))
    assert back == verdict() and back.action_for("cf1") == "land"


@pytest.mark.parametrize(
    ("level", "vehicles", "actions", "words"),
    [
        ("land", ("cf1",), ("land", "ok"), "1 vehicles but 2 actions"),
        ("land", ("cf1",), ("panic",), "must be one of"),
        ("land", ("cf1",), ("cut",), "level is land"),
        ("warn", ("cf1",), ("land",), "level is warn"),
        ("ok", ("cf1",), ("hold",), "level is ok"),
    ],
)
def test_inconsistent_verdicts_cannot_be_built(level, vehicles, actions, words):
    with pytest.raises(m.MessageError, match=words):
        verdict(level, vehicles, actions)


def test_a_level_above_the_actions_is_allowed():
    assert verdict("stop", ("cf1",), ("land",)).level == "stop"
    assert verdict("warn", ("cf1",), ("hold",)).action_for("cf1") == "hold"


def link(**kw):
    base = dict(t_s=1.0, seq=0, radio="radio_a", vehicle="cf1", sent=10, acked=9, lost=0,
                latency_ms=2.0)  # fmt: skip
    return m.LinkStats(**{**base, **kw})


def test_link_stats_new_fields_default_to_unknown_and_are_checked():
    old = link()
    assert math.isnan(old.ack_ratio) and math.isnan(old.battery_v) and math.isnan(old.thrust_n)
    assert math.isnan(old.onboard_yaw_rad)
    new = link(ack_ratio=0.9, battery_v=3.9, thrust_n=0.33, onboard_yaw_rad=-0.2)
    assert codec.decode(codec.encode(new)) == new
    for field, bad in (("ack_ratio", 1.5), ("ack_ratio", -0.1), ("battery_v", -1.0),
                       ("thrust_n", math.inf), ("onboard_yaw_rad", math.inf)):  # fmt: skip
        with pytest.raises(m.MessageError, match=field):
            dataclasses.replace(new, **{field: bad})


def health(**kw):
    base = dict(t_s=2.0, seq=1, source="mock", window_s=1.0, frame_rate_hz=120.0,
                vehicles=("cf1", "cf2"), occluded_fraction=(0.0, 0.5), rejected=(0, 3))  # fmt: skip
    return m.MocapHealth(**{**base, **kw})


def test_mocap_health_has_its_topic_and_checks_its_per_vehicle_fields():
    h = health()
    assert topics.topic_of(h) == b"mocap_health"
    assert codec.decode(codec.encode(h)) == h
    assert math.isnan(health(frame_rate_hz=math.nan).frame_rate_hz)
    for bad, words in (
        (dict(rejected=(0,)), "one entry per vehicle"),
        (dict(occluded_fraction=(0.0, 1.5)), r"\[0, 1\]"),
        (dict(rejected=(0, -1)), "rejected"),
        (dict(rejected=(0, 1.5)), "integer"),
        (dict(window_s=0.0), "window_s"),
    ):
        with pytest.raises(m.MessageError, match=words):
            health(**bad)
