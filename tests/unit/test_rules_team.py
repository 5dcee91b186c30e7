"""Supervisor rules on links, batteries, controllers and mocap health."""

import dataclasses
import math

import pytest

from groundstation.messages import ControlDiagnostics, LinkStats, TimingStats
from groundstation.safety import rules, rules_team
from models.plant import battery
from tests.unit.test_rules import SUP, TEAM, VEHICLES, fresh, health, healthy, judge

TEAM_RATES = rules.Team(VEHICLES, TEAM.processes, {"cf1": 400.0, "cf2": 400.0, "cf3": 200.0})
HOVER_N = 0.034 * 9.81


def link(vehicle="cf1", t_s=10.0, **kw):
    base = dict(
        t_s=t_s,
        seq=0,
        radio="radio_a",
        vehicle=vehicle,
        sent=100,
        acked=0,
        lost=0,
        latency_ms=math.nan,
    )
    return LinkStats(**{**base, **kw})


def test_unknown_link_figures_are_not_bad():
    mem = rules.remember_link(healthy(), link(), 10.0, SUP)
    assert judge(mem).level == "ok"


def test_link_ack_ratio_and_latency_limits_warn_for_that_vehicle():
    low = rules.remember_link(healthy(), link(ack_ratio=0.85), 10.0, SUP)
    j = judge(low)
    assert j.actions == ("warn", "ok", "ok") and "ack ratio 0.85 < 0.9" in j.reasons[0]
    assert judge(rules.remember_link(healthy(), link(ack_ratio=0.95), 10.0, SUP)).level == "ok"
    slow = rules.remember_link(healthy(), link("cf2", latency_ms=12.0), 10.0, SUP)
    assert judge(slow).actions == ("ok", "warn", "ok")


def battery_over(mem, vehicle, voltage_v, thrust_n, t0, seconds):
    t = t0
    while t <= t0 + seconds + 1e-9:
        mem = rules.remember_link(
            mem, link(vehicle, t, battery_v=voltage_v, thrust_n=thrust_n), t, SUP
        )
        t += 0.1
    return mem, t - 0.1


def test_battery_critical_lands_the_vehicle_after_it_persists():
    mem, t = battery_over(healthy(), "cf3", 3.6, 0.0, 10.0, 0.5 * SUP.battery.persist_s)
    assert judge(fresh(mem, t), t).level == "ok"
    mem, t = battery_over(mem, "cf3", 3.6, 0.0, t + 0.1, SUP.battery.persist_s)
    j = judge(fresh(mem, t), t)
    assert j.actions == ("ok", "ok", "land") and "< 3.7 V" in j.reasons[0]
    warn, t = battery_over(healthy(), "cf3", 3.75, 0.0, 10.0, SUP.battery.persist_s + 0.1)
    assert judge(fresh(warn, t), t).actions == ("ok", "ok", "warn")


def test_the_bottom_vehicle_under_load_is_not_landed_with_charge_left():
    bottom_n = 1.6 * HOVER_N
    params = battery.BatteryParams(internal_resistance_ohm=SUP.battery.internal_resistance_ohm)
    r = battery.reading(battery.BatteryState(soc=battery.soc_of(3.95, params)), bottom_n, params)
    assert r.terminal_v < SUP.battery.critical_v  # raw, it would trip the critical level
    mem, t = battery_over(healthy(), "cf3", r.terminal_v, bottom_n, 10.0, 2.0)
    j = judge(fresh(mem, t), t)
    assert j.level == "ok", j.reasons
    assert mem.battery["cf3"].ocv_v == pytest.approx(3.95, abs=1e-6)
    # with the thrust unknown there is no compensation: the conservative side
    blind, t = battery_over(healthy(), "cf3", r.terminal_v, math.nan, 10.0, 2.0)
    assert judge(fresh(blind, t), t).action_for("cf3") == "land"


def test_a_recovery_resets_the_battery_timer():
    mem, t = battery_over(healthy(), "cf1", 3.6, 0.0, 10.0, 0.8 * SUP.battery.persist_s)
    mem, t = battery_over(mem, "cf1", 3.9, 0.0, t + 0.1, 0.1)
    mem, t = battery_over(mem, "cf1", 3.6, 0.0, t + 0.1, 0.8 * SUP.battery.persist_s)
    assert judge(fresh(mem, t), t).level == "ok"


def timing(vehicle, t_s, late, status="ok"):
    return TimingStats(
        t_s=t_s,
        seq=0,
        process=f"ctl-{vehicle}",
        vehicle=vehicle,
        period_ms=2.5,
        solve_ms=1.0,
        late_ticks=late,
        mocap_to_command_ms=5.0,
        status=status,
    )


def controller_over(statuses, late_per_s=0.0, vehicle="cf1", t0=10.0, rate_hz=50.0):
    mem, t = healthy(t0), t0
    for k, status in enumerate(statuses):
        t = t0 + k / rate_hz
        mem = rules.remember_controller(
            mem, timing(vehicle, t, int(late_per_s * (t - t0)), status), t, SUP.controller_window_s
        )
    return mem, t


def test_solver_failures_above_their_fraction_land_the_vehicle():
    few, t = controller_over(["ok"] * 45 + ["fallback_plan"] * 5)
    assert judge(fresh(few, t), t).level == "ok"
    many, t = controller_over(["ok"] * 35 + ["fallback_plan"] * 15)
    j = judge(fresh(many, t), t)
    assert j.actions == ("land", "ok", "ok") and "15 of 50 controller steps failed" in j.reasons[0]


def test_a_plan_that_ran_out_lands_at_once_and_loop_modes_are_not_solves():
    ran_out, t = controller_over(["ok"] * 20 + ["hover"])
    assert judge(fresh(ran_out, t), t).action_for("cf1") == "land"
    idle, t = controller_over(["zero"] * 30 + ["fallback_plan"] * 4)
    assert judge(fresh(idle, t), t).level == "ok"  # 4 failures of 4 solves: too few to judge


def test_old_samples_leave_the_window():
    mem, t = controller_over(["fallback_plan"] * 20 + ["ok"] * 80)
    assert judge(fresh(mem, t), t).level == "ok"


def test_diagnostics_statuses_count_too():
    mem = healthy()
    for k in range(10):
        t = 10.0 + 0.05 * k
        diag = ControlDiagnostics(
            t_s=t,
            seq=k,
            vehicle="cf2",
            a_model_m_s2=(0, 0, 0),
            a_sigma_m_s2=(0, 0, 0),
            plan_positions_m=(),
            solve_ms=1.0,
            status="fallback_plan",
        )
        mem = rules.remember_controller(mem, diag, t, SUP.controller_window_s)
    assert judge(fresh(mem, t), t).action_for("cf2") == "land"


def test_late_ticks_above_their_fraction_warn():
    mem, t = controller_over(["ok"] * 50, late_per_s=0.6 * 400.0)
    j = rules.judge(SUP, TEAM_RATES, fresh(mem, t), t)
    assert j.actions == ("warn", "ok", "ok") and "late" in j.reasons[0]
    calm, t = controller_over(["ok"] * 50, late_per_s=0.2 * 400.0)
    assert rules.judge(SUP, TEAM_RATES, fresh(calm, t), t).level == "ok"


def to_radio(mem, vehicle, ms, t0=10.0, n=10, period_s=0.1, guard=False):
    """``n`` link timing reports of ``vehicle``: ``ms`` from the tick to the radio driver."""
    for k in range(n):
        t = t0 + k * period_s
        msg = TimingStats(t_s=t, seq=k, process="link-radio_a", vehicle=vehicle, period_ms=2.5,
                          solve_ms=ms, late_ticks=0, status="ok",
                          mocap_to_command_ms=math.nan if guard else ms + 8.0)  # fmt: skip
        mem = rules.remember_to_radio(mem, msg, SUP.controller_window_s)
    return mem, t


def test_a_command_latency_past_the_controllers_margin_lands_that_vehicle():
    assert SUP.command_latency_max_ms == 30.0 and SUP.actions.command_latency == "land"
    quick, t = to_radio(healthy(), "cf2", 6.0)
    quick = rules.remember_link(quick, link("cf2", t, latency_ms=40.0), t, SUP)  # 6 + 20 ms
    j = judge(fresh(quick, t), t)
    assert j.actions == ("ok", "warn", "ok") and "link latency 40.0 ms" in j.reasons[0]
    assert not any("command latency" in r for r in j.reasons)  # the link rule's warning only
    slow = rules.remember_link(quick, link("cf2", t, latency_ms=50.0), t, SUP)  # 6 + 25 ms
    j = judge(fresh(slow, t), t)
    assert j.actions == ("ok", "land", "ok"), j.reasons
    said = "cf2: command latency about 31.0 ms (tick to radio 6.0 ms, half the link's 50.0 ms"
    assert any(r.startswith(said) for r in j.reasons), j.reasons
    far, t = to_radio(healthy(), "cf1", 31.0)  # no round trip known (mock link): 0
    assert judge(fresh(far, t), t).actions == ("land", "ok", "ok")


def test_the_command_latency_wants_recent_controller_commands():
    few, t = to_radio(healthy(), "cf1", 40.0, n=rules_team.MIN_LATENCY_SAMPLES - 1)
    assert judge(fresh(few, t), t).level == "ok"  # too few reports to judge
    guard, t = to_radio(healthy(), "cf1", 40.0, guard=True)
    assert guard.to_radio_ms == {} and judge(fresh(guard, t), t).level == "ok"  # the guard's
    old, t = to_radio(healthy(), "cf1", 40.0)
    later = t + SUP.controller_window_s + 0.05  # the link stopped reporting: not this rule's
    assert judge(fresh(old, later), later).level == "ok"
    mixed, t = to_radio(healthy(), "cf1", 40.0, n=4)
    mixed, t = to_radio(mixed, "cf1", 2.0, t0=t + 0.1, n=6)  # a burst, then quick again
    assert judge(fresh(mixed, t), t).level == "ok"  # the median


def test_mocap_frame_rate_outside_its_band_warns_the_team():
    for rate, level in ((120.0, "ok"), (60.0, "warn"), (200.0, "warn"), (math.nan, "warn")):
        mem = rules.remember_health(healthy(), health(10.0, rate=rate), 10.0)
        j = judge(mem)
        assert j.level == level, rate
        if level == "warn":
            assert set(j.actions) == {"warn"} and "frame rate" in j.reasons[0]


def test_no_mocap_health_warns():
    mem = dataclasses.replace(healthy(), health=None)
    assert "mocap health reported never" in judge(mem).reasons
    late = 10.0 + SUP.mocap_health_timeout_s + 0.05
    stale = healthy(10.0)
    for v in VEHICLES:  # keep the states fresh
        stale = rules.remember_state(
            stale, dataclasses.replace(stale.states[v], t_s=late), late, SUP
        )
    j = rules.judge(SUP, rules.Team(VEHICLES), stale, late)
    assert j.level == "warn" and "not for" in j.reasons[0]


def test_occlusion_and_rejected_poses_warn_for_that_vehicle():
    mem = rules.remember_health(healthy(), health(10.0, occluded=(0.0, 0.5, 0.0)), 10.0)
    j = judge(mem)
    assert j.actions == ("ok", "warn", "ok") and "occluded in 50%" in j.reasons[0]
    mem = rules.remember_health(healthy(), health(10.0, rejected=(0, 0, 2)), 10.0)
    j = judge(mem)
    assert j.actions == ("ok", "ok", "warn") and "2 mocap poses rejected" in j.reasons[0]
    # the count no longer grows: the warning ends after a second
    quiet = rules.remember_health(mem, health(11.5, rejected=(0, 0, 2)), 11.5)
    assert "rejected" not in " ".join(rules.judge(SUP, rules.Team(VEHICLES), quiet, 11.5).reasons)
