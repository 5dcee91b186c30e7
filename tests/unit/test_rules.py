"""Supervisor rules: each trips at its threshold with its configured action and scope; a
tumbling or cut vehicle is cut alone and the vehicles below it evade (land, leaving the
column fast); the team level is the
worst; stamps from the future are refused, never latched."""

import dataclasses
import math

import pytest

from groundstation.config import load_config
from groundstation.messages import Heartbeat, MocapHealth, VehicleState, Verdict
from groundstation.safety import rules
from groundstation.safety.actions import Finding, resolve

CFG = load_config("config/tight_istack.toml")
SUP = CFG.supervisor
VEHICLES = ("cf1", "cf2", "cf3")
STACK = {"cf1": (0.0, 0.0, 1.2), "cf2": (0.0, 0.0, 1.0), "cf3": (0.0, 0.0, 0.8)}
TEAM = rules.Team(VEHICLES, {"mocap": True, "ctl-cf1": True, "viewer": False})


def state(v, p, t_s=10.0, valid=True, tilt_rad=0.0, vel=(0.0, 0.0, 0.0)):
    return VehicleState(
        t_s=t_s,
        seq=0,
        vehicle=v,
        source="mocap",
        position_m=p,
        velocity_m_s=vel,
        quaternion_xyzw=(math.sin(tilt_rad / 2), 0.0, 0.0, math.cos(tilt_rad / 2)),
        body_rates_rad_s=(0.0, 0.0, 0.0),
        valid=valid,
    )


def health(t_s, rate=120.0, occluded=(0.0, 0.0, 0.0), rejected=(0, 0, 0)):
    return MocapHealth(
        t_s=t_s,
        seq=0,
        source="mock",
        window_s=1.0,
        frame_rate_hz=rate,
        vehicles=VEHICLES,
        occluded_fraction=occluded,
        rejected=rejected,
    )


def remember(mem, msg, now=None, settings=SUP):
    return rules.remember_state(mem, msg, msg.t_s if now is None else now, settings)


def healthy(t_s=10.0, settings=SUP):
    mem = rules.Memory()
    for v, p in STACK.items():
        mem = remember(mem, state(v, p, t_s), settings=settings)
    for name in TEAM.processes:
        mem = rules.remember_heartbeat(
            mem, Heartbeat(t_s=t_s, seq=0, process=name, state="ready"), t_s
        )
    return rules.remember_health(mem, health(t_s), t_s)


def fresh(mem, t_s):
    """``mem`` with every state, heartbeat and health report renewed at ``t_s``."""
    for st in mem.states.values():
        mem = remember(mem, dataclasses.replace(st, t_s=t_s))
    for name in TEAM.processes:
        mem = rules.remember_heartbeat(
            mem, Heartbeat(t_s=t_s, seq=9, process=name, state="flying"), t_s
        )
    return rules.remember_health(mem, dataclasses.replace(mem.health, t_s=t_s), t_s)


def judge(mem, t_s=10.0, settings=SUP, team=TEAM):
    return rules.judge(settings, team, mem, t_s)


def with_actions(**actions):
    return dataclasses.replace(SUP, actions=dataclasses.replace(SUP.actions, **actions))


def test_the_tight_stack_in_its_slots_is_ok_for_every_vehicle():
    j = judge(healthy())
    assert j.level == "ok" and j.reasons == ()
    assert j.vehicles == VEHICLES and j.actions == ("ok", "ok", "ok")


def test_mocap_staleness_trips_after_its_threshold_only():
    mem = healthy(10.0)
    assert judge(mem, 10.0 + SUP.mocap_stale_s * 0.9).level == "ok"
    late = 10.0 + SUP.mocap_stale_s * 1.1
    mem = rules.remember_heartbeat(
        mem, Heartbeat(t_s=late, seq=1, process="mocap", state="ready"), late
    )
    j = rules.judge(SUP, rules.Team(VEHICLES, {"mocap": True}), mem, late)
    assert j.level == "land" and j.actions == ("land",) * 3  # default land_all
    assert len(j.reasons) == 3 and all("no valid mocap" in r for r in j.reasons)


def test_an_invalid_or_older_state_does_not_refresh_a_vehicle():
    mem = healthy(10.0)
    mem2 = remember(mem, state("cf1", STACK["cf1"], 11.0, valid=False))
    mem2 = remember(mem2, state("cf1", STACK["cf1"], 9.0))
    assert mem2.states["cf1"].t_s == 10.0


def test_a_vehicle_never_seen_means_land_for_everyone():
    team = rules.Team(VEHICLES + ("cf4",), TEAM.processes)
    j = judge(healthy(), team=team)
    assert j.level == "land" and j.reasons == ("cf4: never seen by mocap",)
    assert set(j.actions) == {"land"}


def test_a_state_from_the_future_is_refused_counted_and_never_latched():
    mem = healthy(10.0)
    ahead = remember(mem, state("cf1", STACK["cf1"], 12.0), now=10.0)
    ahead = remember(ahead, state("cf1", STACK["cf1"], 12.5), now=10.01)
    assert ahead.states["cf1"].t_s == 10.0  # the good state stays
    assert ahead.rejected["cf1"].count == 2
    j = judge(ahead, 10.02)
    assert j.action_for("cf1") == "warn" and "2 states stamped ahead" in j.reasons[0]
    # the future stamp does not hold staleness off: cf1 goes stale on time
    later = 10.0 + 1.5 * SUP.mocap_stale_s
    j = judge(ahead, later)
    assert any(r.startswith("cf1: no valid mocap") for r in j.reasons)
    # within the tolerance a stamp is accepted (clocks of two machines)
    close = remember(mem, state("cf1", STACK["cf1"], 10.0 + 0.5 * SUP.future_tolerance_s), now=10.0)
    assert close.states["cf1"].t_s > 10.0 and "cf1" not in close.rejected


@pytest.mark.parametrize(
    ("name", "level"), [("mocap", "land"), ("ctl-cf1", "land"), ("viewer", "warn")]
)
def test_a_silent_process_trips_by_criticality(name, level):
    mem = healthy(10.0)
    t = 10.0 + SUP.heartbeat_timeout_s + 0.01
    for v, p in STACK.items():
        mem = remember(mem, state(v, p, t))
    mem = rules.remember_health(mem, health(t), t)
    for other in TEAM.processes:
        if other != name:
            mem = rules.remember_heartbeat(
                mem, Heartbeat(t_s=t, seq=1, process=other, state="flying"), t
            )
    j = judge(mem, t)
    assert j.level == level and j.reasons[0].startswith(f"{name}: silent")
    assert set(j.actions) == {level}


def test_a_failed_process_means_land():
    mem = rules.remember_heartbeat(
        healthy(), Heartbeat(t_s=10.0, seq=1, process="ctl-cf1", state="failed"), 10.0
    )
    assert judge(mem).level == "land"


def test_separation_ellipsoid_is_elongated_vertically_and_its_action_configurable():
    xy, z = SUP.separation.xy_m, SUP.separation.z_m
    close_below = remember(healthy(), state("cf3", (0.0, 0.0, 1.0 - 0.9 * z), 10.01))
    j = judge(close_below)
    assert j.level == "land" and "cf2 and cf3" in j.reasons[0] and set(j.actions) == {"land"}
    pair = judge(close_below, settings=with_actions(separation="land"))
    assert pair.actions == ("ok", "land", "land")
    beside = remember(healthy(), state("cf3", (1.1 * xy, 0.0, 1.0), 10.01))
    assert judge(beside).level == "ok"


def test_geofence_lands_the_vehicle_outside_and_only_it():
    above = (0.0, 0.0, SUP.geofence.max_m[2] + 0.1)
    j = judge(remember(healthy(), state("cf1", above, 10.01)))
    assert j.actions == ("land", "ok", "ok") and j.level == "land"
    assert "outside the geofence" in j.reasons[0]


def test_geofence_look_ahead_trips_before_the_vehicle_leaves():
    edge_x = SUP.geofence.max_m[0] - 0.1
    leaving = state("cf1", (edge_x, 0.0, 1.2), 10.01, vel=(0.5, 0.0, 0.0))
    j = judge(remember(healthy(), leaving))
    assert j.action_for("cf1") == "land" and "within 0.5 s" in j.reasons[0]
    staying = state("cf1", (edge_x, 0.0, 1.2), 10.01, vel=(0.1, 0.0, 0.0))
    assert judge(remember(healthy(), staying)).level == "ok"
    # the floor is not a fence to look ahead at: a landing vehicle descends onto it
    landing = state("cf1", (0.0, 0.0, 0.05), 10.01, vel=(0.0, 0.0, -0.5))
    assert judge(remember(healthy(), landing)).action_for("cf1") == "ok"


def test_a_vehicle_that_keeps_leaving_the_geofence_is_cut_alone_after_the_grace_time():
    hi = SUP.geofence.max_m[0]
    mem = healthy()
    t, x = 10.0, hi + 0.05
    while t < 10.0 + SUP.geofence_grace_s + 0.05:
        t, x = t + 0.05, x + 0.02
        mem = remember(mem, state("cf1", (x, 0.0, 1.2), t, vel=(0.4, 0.0, 0.0)))
        for v in ("cf2", "cf3"):
            mem = remember(mem, state(v, (0.0, 0.0, STACK[v][2]), t))
    mem = rules.remember_health(mem, health(t), t)
    mem = rules.remember_heartbeat(mem, Heartbeat(t_s=t, seq=2, process="mocap", state="ready"), t)
    team = rules.Team(VEHICLES, {"mocap": True})
    j = rules.judge(SUP, team, mem, t)
    assert j.actions == ("cut", "ok", "ok") and j.level == "stop"
    assert "still leaving" in j.reasons[0]
    # turning back inside the grace: no escalation
    back = remember(mem, state("cf1", (x, 0.0, 1.2), t + 0.05, vel=(-0.4, 0.0, 0.0)))
    assert rules.judge(SUP, team, back, t + 0.05).action_for("cf1") == "land"


def tilted_for(seconds, tilt_deg, t0=10.0, mem=None):
    mem = mem or healthy(t0)
    t = t0
    while t <= t0 + seconds + 1e-9:
        mem = remember(mem, state("cf1", STACK["cf1"], t, tilt_rad=math.radians(tilt_deg)))
        for v in ("cf2", "cf3"):
            mem = remember(mem, state(v, STACK[v], t))
        t += 0.01
    mem = rules.remember_health(mem, health(t), t)
    for name in TEAM.processes:
        mem = rules.remember_heartbeat(
            mem, Heartbeat(t_s=t, seq=3, process=name, state="flying"), t
        )
    return mem, t


def test_a_tilt_warns_and_a_tumble_cuts_that_vehicle_and_lands_the_ones_below_evading():
    short, t = tilted_for(0.5 * SUP.tumble_s, SUP.tilt_max_deg + 10)
    j = judge(short, t)
    assert j.actions == ("warn", "ok", "ok") and "tilted 70 deg" in j.reasons[0]
    long, t = tilted_for(SUP.tumble_s + 0.02, SUP.tilt_max_deg + 10)
    j = judge(long, t)
    assert j.actions == ("cut", "evade", "evade") and j.level == "stop"
    assert "tumbling" in j.reasons[0]
    assert "cf3: below cut cf1 (downwash column)" in j.reasons
    assert j.cut == {"cf1": j.reasons[0]}


def test_upside_down_cuts_after_a_tenth_of_a_second():
    mem, t = tilted_for(0.12, 150.0)
    j = judge(mem, t)
    assert j.action_for("cf1") == "cut" and "upside down" in j.reasons[0]


def test_a_cut_is_latched_and_keeps_the_column_below_landing():
    mem, t = tilted_for(SUP.tumble_s + 0.02, 80.0)
    j = judge(mem, t)
    mem = rules.remember_cuts(mem, j.cut)
    upright, t2 = tilted_for(0.1, 0.0, t + 0.01, mem)  # the mocap says upright again
    j2 = judge(upright, t2)
    assert j2.actions == ("cut", "evade", "evade") and "cut earlier" in j2.reasons[0]
    assert rules.remember_cuts(upright, j2.cut) is upright


def test_only_the_vehicles_in_the_column_land():
    positions = {"cf1": (0.0, 0.0, 1.2), "cf2": (0.0, 0.1, 1.0), "cf3": (0.5, 0.0, 0.8)}
    res = resolve(
        [Finding("tumble", "cut", "cf1 tumbling", ("cf1",))],
        VEHICLES,
        positions,
        SUP.downwash_radius_m,
    )
    assert res.actions == {"cf1": "cut", "cf2": "evade", "cf3": "ok"}
    # a vehicle above the cut one is not in its column
    res = resolve(
        [Finding("tumble", "cut", "cf3 tumbling", ("cf3",))], VEHICLES, STACK, SUP.downwash_radius_m
    )
    assert res.actions == {"cf1": "ok", "cf2": "ok", "cf3": "cut"} and res.level == "stop"


@pytest.mark.parametrize(
    ("action", "expected", "level"),
    [
        ("warn", ("warn", "ok", "ok"), "warn"),
        ("hold", ("hold", "ok", "ok"), "warn"),
        ("hold_all", ("hold", "hold", "hold"), "warn"),
        ("land", ("land", "ok", "ok"), "land"),
        ("land_all", ("land", "land", "land"), "land"),
        ("cut", ("cut", "evade", "evade"), "stop"),
        ("cut_all", ("cut", "cut", "cut"), "stop"),
    ],
)
def test_every_action_has_its_scope(action, expected, level):
    found = [Finding("geofence", action, "cf1 out", ("cf1",))]
    res = resolve(found, VEHICLES, STACK, SUP.downwash_radius_m)
    assert tuple(res.actions[v] for v in VEHICLES) == expected and res.level == level


def test_a_team_finding_reaches_every_vehicle_and_the_worst_action_wins():
    found = [
        Finding("mocap_rate", "hold", "rate low"),
        Finding("link", "land", "cf2 link", ("cf2",)),
        Finding("battery_warn", "warn", "cf3 battery", ("cf3",)),
    ]
    res = resolve(found, VEHICLES, STACK, SUP.downwash_radius_m)
    assert res.actions == {"cf1": "hold", "cf2": "land", "cf3": "hold"} and res.level == "land"


def test_a_judgement_makes_a_consistent_verdict():
    long, t = tilted_for(SUP.tumble_s + 0.02, 80.0)
    j = judge(long, t)
    v = Verdict(
        t_s=t,
        seq=0,
        level=j.level,
        reasons=j.reasons,
        valid_for_s=0.1,
        vehicles=j.vehicles,
        actions=j.actions,
    )
    assert v.action_for("cf1") == "cut" and v.action_for("cf3") == "evade"


def test_tilt_angle():
    assert rules.tilt_deg((0.0, 0.0, 0.0, 1.0)) == 0.0
    assert rules.tilt_deg((1.0, 0.0, 0.0, 0.0)) == pytest.approx(180.0)
    assert rules.worst("warn", "land") == "land" and rules.worst("stop", "ok") == "stop"


def refused_for(seconds, reasons, t0=10.0):
    """cf1's poses refused by the mocap gate (``reasons`` in turn) every 10 ms for
    ``seconds``; the others seen; everything else fresh (staleness aside)."""
    mem, t, k = healthy(t0), t0, 0
    while t <= t0 + seconds + 1e-9:
        st = state("cf1", STACK["cf1"], t, valid=False)
        mem = remember(mem, dataclasses.replace(st, refused=reasons[k % len(reasons)]))
        for v in ("cf2", "cf3"):
            mem = remember(mem, state(v, STACK[v], t))
        t, k = t + 0.01, k + 1
    return mem, t


def test_poses_refused_as_flips_for_a_tenth_of_a_second_cut_the_vehicle_alone():
    """A tumble faster than the gyro's range is never an accepted tilt: the gate refuses it
    as flips (then as jumps, once the vehicle falls); refused since a flip for 0.1 s: cut."""
    short, t = refused_for(0.05, ["flip"])
    assert judge(short, t).action_for("cf1") != "cut"
    mem, t = refused_for(0.12, ["flip", "jump"])
    j = judge(mem, t)
    assert j.action_for("cf1") == "cut" and j.cut.keys() == {"cf1"}
    assert "cf1: tumbling, poses refused as flips" in j.reasons[0]


def test_refused_jumps_and_swaps_alone_are_not_a_tumble_and_an_accepted_pose_ends_a_run():
    mem, t = refused_for(0.5, ["jump", "swap"])
    assert "tumbling" not in " ".join(judge(mem, t).reasons)
    mem, t = refused_for(0.05, ["flip"])
    mem = remember(mem, state("cf1", STACK["cf1"], t))  # taken again: the run is over
    after = remember(mem, dataclasses.replace(state("cf1", STACK["cf1"], t + 0.1, valid=False),
                                              refused="jump"))  # fmt: skip
    assert "tumbling" not in " ".join(judge(after, t + 0.1).reasons)
