"""The dead-link rule (rules_team.dead_links), pure: link health in, findings and actions out.

A link is dead when no packet was acknowledged for ``link_dead_s`` while packets were sent,
or when its recent ack ratio stays at or below ``link_dead_ack_ratio`` that long; its vehicle
is lost: cut, and the vehicles above and below it in its column evade (land, leaving the
column fast). A degraded link only warns; unknown figures are no evidence."""

import dataclasses
import math

import numpy as np
import pytest

from groundstation.messages import LinkStats
from groundstation.safety import rules
from groundstation.safety.rules_team import DEAD_MIN_UNANSWERED, dead_links
from tests.unit.test_rules import STACK, SUP, TEAM, VEHICLES, fresh, healthy, judge

PERIOD_S = 0.1  # the link process's LinkStats period
RATE_HZ = 200.0  # transactions per second


def stats(vehicle, t_s, sent, acked, ratio=math.nan):
    return LinkStats(t_s=t_s, seq=0, radio="radio_a", vehicle=vehicle, sent=sent, acked=acked,
                     lost=sent - acked, latency_ms=math.nan, ack_ratio=ratio)  # fmt: skip


def stream(mem, vehicle, t0, seconds, answered=1.0, counts=(0, 0), rng=None, ratio=True):
    """LinkStats of ``vehicle`` every PERIOD_S over ``seconds`` from ``t0``: RATE_HZ packets
    a second, each answered with probability ``answered`` (exactly that fraction without
    ``rng``); ``ratio``: report the window's ack ratio (else NaN). Returns the memory, the
    time and the (sent, acked) counts."""
    sent, acked = counts
    t = t0
    for _ in range(round(seconds / PERIOD_S)):
        t += PERIOD_S
        n = round(RATE_HZ * PERIOD_S)
        k = int(rng.binomial(n, answered)) if rng is not None else round(n * answered)
        sent, acked = sent + n, acked + k
        mem = rules.remember_link(mem, stats(vehicle, t, sent, acked, k / n if ratio else
                                             math.nan), t, SUP)  # fmt: skip
    return mem, t, (sent, acked)


def flying(seconds=1.0, t0=10.0):
    """A healthy team whose three links answered every packet for ``seconds``."""
    mem = healthy(t0)
    counts = {}
    for v in VEHICLES:
        mem, t, counts[v] = stream(mem, v, t0, seconds)
    return fresh(mem, t), t, counts


def lost(found):
    return [f for f in found if f.rule == "link_dead"]


def test_a_healthy_link_is_not_dead():
    mem, t, _ = flying(2.0)
    assert lost(dead_links(SUP, TEAM, mem, t)) == []
    assert judge(mem, t).level == "ok"


def test_a_link_silent_for_link_dead_s_loses_its_vehicle_and_its_column_evades():
    mem, t, counts = flying()
    mem, t2, c = stream(mem, "cf2", t, SUP.link_dead_s - PERIOD_S, 0.0, counts["cf2"])
    mem = fresh(mem, t2)
    early = judge(mem, t2)
    assert "link dead" not in " ".join(early.reasons)  # not yet: only the warning
    assert early.actions == ("ok", "warn", "ok")
    mem, t3, _ = stream(mem, "cf2", t2, 2 * PERIOD_S, 0.0, c)
    mem = fresh(mem, t3)
    j = judge(mem, t3)
    assert j.actions == ("evade", "cut", "evade") and j.level == "stop"
    assert any(r.startswith("cf2: link dead (no packet acknowledged for") for r in j.reasons)
    assert "cf1: above lost cf2 (its column)" in j.reasons
    assert "cf3: below lost cf2 (its column)" in j.reasons
    assert set(j.cut) == {"cf2"} and "link dead" in j.cut["cf2"]


def test_only_the_column_of_the_lost_vehicle_evades():
    mem, t, counts = flying()
    beside = dict(STACK, cf1=(0.6, 0.0, 1.2))  # cf1 is out of cf2's column
    for v, p in beside.items():
        moved = dataclasses.replace(mem.states[v], position_m=p, t_s=t + 0.001)
        mem = rules.remember_state(mem, moved, t + 0.001, SUP)
    mem, t2, _ = stream(mem, "cf2", t, 0.5, 0.0, counts["cf2"])
    mem = fresh(mem, t2)
    assert judge(mem, t2).actions == ("ok", "cut", "evade")


def test_a_trickle_at_or_below_the_dead_ratio_is_dead_and_a_poor_link_only_warns():
    mem, t, counts = flying()
    trickle, t2, _ = stream(mem, "cf3", t, SUP.link_dead_s + 2 * PERIOD_S,
                            SUP.link_dead_ack_ratio, counts["cf3"])  # fmt: skip
    found = lost(dead_links(SUP, TEAM, trickle, t2))
    assert [f.vehicles for f in found] == [("cf3",)] and "ack ratio 0.10 <=" in found[0].reason
    poor, t3, _ = stream(mem, "cf3", t, 2.0, 2 * SUP.link_dead_ack_ratio, counts["cf3"])
    assert lost(dead_links(SUP, TEAM, poor, t3)) == []
    assert judge(fresh(poor, t3), t3).actions == ("ok", "ok", "warn")


def test_20_percent_random_loss_never_kills_a_link():
    rng = np.random.default_rng(7)
    mem, t, counts = flying()
    for _ in range(30):  # 30 s in 1 s pieces, judged at every report's end
        mem, t, counts["cf3"] = stream(mem, "cf3", t, 1.0, 0.8, counts["cf3"], rng)
        assert lost(dead_links(SUP, TEAM, mem, t)) == []


def test_no_link_health_nan_ratios_and_a_link_that_never_answered_are_not_evidence():
    mem = fresh(healthy(), 20.0)
    assert dead_links(SUP, TEAM, mem, 20.0) == []  # no LinkStats at all
    # a link that knows no acks: nothing acknowledged ever, NaN ratios, packets sent
    unknown, t, _ = stream(mem, "cf1", 20.0, 2.0, 0.0, ratio=False)
    assert dead_links(SUP, TEAM, unknown, t) == []
    assert judge(fresh(unknown, t), t).level == "ok"
    # NaN ratios do not hide a link that answered and then fell silent
    mem, t, counts = flying()
    silent, t2, _ = stream(mem, "cf1", t, 0.5, 0.0, counts["cf1"], ratio=False)
    assert [f.vehicles for f in lost(dead_links(SUP, TEAM, silent, t2))] == [("cf1",)]


def test_a_vehicle_that_never_flew_is_not_lost():
    mem = fresh(healthy(), 20.0)
    for k in range(20):  # connected, nothing sent yet (sent 0, ratio NaN)
        mem = rules.remember_link(mem, stats("cf2", 20.0 + 0.1 * k, 0, 0), 20.0 + 0.1 * k, SUP)
    assert dead_links(SUP, TEAM, mem, 22.0) == []


def test_silence_without_sending_is_quiet_not_dead():
    """A vehicle the ground sends nothing (its onboard commander lands it): no answers, but
    fewer than DEAD_MIN_UNANSWERED packets went unanswered."""
    mem, t, counts = flying()
    sent, acked = counts["cf2"]
    quiet = sent + DEAD_MIN_UNANSWERED - 1
    for k in range(1, 20):
        mem = rules.remember_link(mem, stats("cf2", t + 0.1 * k, quiet, acked), t + 0.1 * k, SUP)
    assert dead_links(SUP, TEAM, mem, t + 2.0) == []


def test_a_restarted_link_process_counts_from_its_restart():
    """The standby takes the radio 0.5 s after the active process's last report: its
    counters start again, its silence counts from its first report."""
    mem, t, counts = flying()
    t1 = t + 0.5
    mem = rules.remember_link(mem, stats("cf2", t1, 12, 0, 0.0), t1, SUP)  # not answered yet
    assert lost(dead_links(SUP, TEAM, mem, t1)) == [], "not the old process's silence"
    mem = rules.remember_link(mem, stats("cf2", t1 + 0.1, 40, 28, 0.7), t1 + 0.1, SUP)
    mem, t2, _ = stream(mem, "cf2", t1 + 0.1, 0.5, 1.0, (40, 28))
    assert dead_links(SUP, TEAM, mem, t2) == []
    gone = rules.remember_link(mem, stats("cf2", t2 + 0.1, 20, 0), t2 + 0.1, SUP)  # again
    gone, t3, _ = stream(gone, "cf2", t2 + 0.1, 0.5, 0.0, (20, 0))
    assert [f.vehicles for f in lost(dead_links(SUP, TEAM, gone, t3))] == [("cf2",)]


def test_a_lost_vehicle_mocap_never_saw_is_cut_but_not_latched_and_has_no_column():
    mem, t, counts = flying()
    unseen = dataclasses.replace(mem, states={v: s for v, s in mem.states.items() if v != "cf2"})
    unseen, t2, _ = stream(unseen, "cf2", t, 0.5, 0.0, counts["cf2"])
    found = rules.findings(SUP, TEAM, unseen, t2)
    j = judge(unseen, t2)
    assert j.action_for("cf2") == "cut" and lost(found)
    assert j.cut == {}, "never seen: nothing latched"
    assert "its column" not in " ".join(j.reasons)


def test_a_link_that_comes_back_stays_cut():
    mem, t, counts = flying()
    mem, t2, c = stream(mem, "cf2", t, 0.5, 0.0, counts["cf2"])
    j = judge(fresh(mem, t2), t2)
    mem = rules.remember_cuts(mem, j.cut)
    mem, t3, _ = stream(mem, "cf2", t2, 1.0, 1.0, c)
    again = judge(fresh(mem, t3), t3)
    assert lost(rules.findings(SUP, TEAM, fresh(mem, t3), t3)) == []
    assert again.action_for("cf2") == "cut" and "cut earlier" in again.reasons[0]


@pytest.mark.parametrize("dead_s", [0.1, 0.5])
def test_link_dead_s_sets_when_the_link_counts_as_dead(dead_s):
    settings = dataclasses.replace(SUP, link_dead_s=dead_s)
    mem, t, counts = flying()
    mem, t2, _ = stream(mem, "cf2", t, dead_s + 2 * PERIOD_S, 0.0, counts["cf2"])
    assert lost(dead_links(settings, TEAM, mem, t2))
    shorter = t + dead_s - 0.5 * PERIOD_S
    assert not lost(dead_links(settings, TEAM, mem, shorter))
