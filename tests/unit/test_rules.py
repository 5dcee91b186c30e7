"""Supervisor rules: each rule trips at its threshold, the worst level wins, reasons named."""

import math

import pytest

from groundstation.config import load_config
from groundstation.messages import Heartbeat, VehicleState
from groundstation.safety import rules

CFG = load_config("config/tight_istack.toml")
SUP = CFG.supervisor
VEHICLES = ("cf1", "cf2", "cf3")
PROCESSES = {"mocap": True, "ctl-cf1": True, "viewer": False}


def state(v, p, t_s=10.0, valid=True, tilt_rad=0.0):
    return VehicleState(
        t_s=t_s,
        seq=0,
        vehicle=v,
        source="mocap",
        position_m=p,
        velocity_m_s=(0.0, 0.0, 0.0),
        quaternion_xyzw=(math.sin(tilt_rad / 2), 0.0, 0.0, math.cos(tilt_rad / 2)),
        body_rates_rad_s=(0.0, 0.0, 0.0),
        valid=valid,
    )


def healthy(t_s=10.0):
    mem = rules.Memory()
    for v, z in zip(VEHICLES, (1.2, 1.0, 0.8), strict=True):
        mem = rules.remember_state(mem, state(v, (0.0, 0.0, z), t_s))
    for name in PROCESSES:
        mem = rules.remember_heartbeat(
            mem, Heartbeat(t_s=t_s, seq=0, process=name, state="ready"), t_s
        )
    return mem


def judge(mem, t_s=10.0):
    return rules.judge(SUP, VEHICLES, PROCESSES, mem, t_s)


def test_the_tight_stack_in_its_slots_is_ok():
    j = judge(healthy())
    assert j.level == "ok" and j.reasons == ()


def test_mocap_staleness_trips_after_its_threshold_only():
    mem = healthy(10.0)
    assert judge(mem, 10.0 + SUP.mocap_stale_s * 0.9).level == "ok"
    late = 10.0 + SUP.mocap_stale_s * 1.1
    mem = rules.remember_heartbeat(mem, Heartbeat(t_s=late, seq=1, process="mocap",
                                                  state="ready"), late)  # fmt: skip
    j = rules.judge(SUP, VEHICLES, {"mocap": True}, mem, late)
    assert j.level == "land" and len(j.reasons) == 3 and "no valid mocap" in j.reasons[0]


def test_an_invalid_or_older_state_does_not_refresh_a_vehicle():
    mem = healthy(10.0)
    mem2 = rules.remember_state(mem, state("cf1", (0.0, 0.0, 1.2), 11.0, valid=False))
    mem2 = rules.remember_state(mem2, state("cf1", (0.0, 0.0, 1.2), 9.0))
    assert mem2.states["cf1"].t_s == 10.0


def test_a_vehicle_never_seen_means_land():
    j = rules.judge(SUP, VEHICLES + ("cf4",), {}, healthy(), 10.0)
    assert j.level == "land" and j.reasons == ("cf4: never seen by mocap",)


@pytest.mark.parametrize(
    ("name", "level"), [("mocap", "land"), ("ctl-cf1", "land"), ("viewer", "warn")]
)
def test_a_silent_process_trips_by_criticality(name, level):
    mem = healthy(10.0)
    t = 10.0 + SUP.heartbeat_timeout_s + 0.01
    for v, z in zip(VEHICLES, (1.2, 1.0, 0.8), strict=True):
        mem = rules.remember_state(mem, state(v, (0.0, 0.0, z), t))
    for other in PROCESSES:
        if other != name:
            mem = rules.remember_heartbeat(
                mem, Heartbeat(t_s=t, seq=1, process=other, state="flying"), t
            )
    j = judge(mem, t)
    assert j.level == level and j.reasons[0].startswith(f"{name}: silent")


def test_a_failed_process_means_land():
    mem = rules.remember_heartbeat(
        healthy(), Heartbeat(t_s=10.0, seq=1, process="ctl-cf1", state="failed"), 10.0
    )
    assert judge(mem).level == "land"


def test_separation_ellipsoid_is_elongated_vertically():
    xy, z = SUP.separation.xy_m, SUP.separation.z_m
    mem = healthy()
    close_below = rules.remember_state(mem, state("cf3", (0.0, 0.0, 1.0 - 0.9 * z), 10.01))
    assert judge(close_below).level == "land"
    assert "cf2 and cf3" in judge(close_below).reasons[0]
    beside = rules.remember_state(mem, state("cf3", (1.1 * xy, 0.0, 1.0), 10.01))
    assert judge(beside).level == "ok"


def test_geofence_and_tilt():
    above = (0.0, 0.0, SUP.geofence.max_m[2] + 0.1)
    mem = rules.remember_state(healthy(), state("cf1", above, 10.01))
    assert judge(mem).level == "land"
    tilted = rules.remember_state(
        healthy(), state("cf1", (0.0, 0.0, 1.2), 10.01, tilt_rad=math.radians(SUP.tilt_max_deg + 5))
    )
    j = judge(tilted)
    assert j.level == "stop" and "tilted" in j.reasons[0]
    assert rules.tilt_deg((0.0, 0.0, 0.0, 1.0)) == 0.0
    assert rules.tilt_deg((1.0, 0.0, 0.0, 0.0)) == pytest.approx(180.0)


def test_the_worst_level_wins_and_every_reason_is_kept():
    mem = rules.remember_state(
        healthy(), state("cf1", (0.0, 0.0, 1.0), 10.01, tilt_rad=math.radians(80.0))
    )  # tilted and inside cf2's ellipsoid
    j = judge(mem)
    assert j.level == "stop" and len(j.reasons) == 2
    assert rules.worst("warn", "land") == "land" and rules.worst("stop", "ok") == "stop"
