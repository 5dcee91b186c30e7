"""Pre-arm identity and frame checks: every body on its pad, z up, x forward."""

import math

import pytest

from groundstation.config import load_config
from groundstation.messages import VehicleState
from groundstation.safety import prearm

CFG = load_config("config/tight_istack.toml")
LIMITS = CFG.supervisor.prearm
PADS = {v: CFG.vehicles[v].pad_m for v in CFG.vehicle_names}


def on(p, q=(0.0, 0.0, 0.0, 1.0), vehicle="cf1", valid=True):
    return VehicleState(
        t_s=1.0,
        seq=0,
        vehicle=vehicle,
        source="mocap",
        position_m=p,
        velocity_m_s=(0.0, 0.0, 0.0),
        quaternion_xyzw=q,
        body_rates_rad_s=(0.0, 0.0, 0.0),
        valid=valid,
    )


def yawed(deg):
    h = math.radians(deg) / 2
    return (0.0, 0.0, math.sin(h), math.cos(h))


def rolled(deg):
    h = math.radians(deg) / 2
    return (math.sin(h), 0.0, 0.0, math.cos(h))


def on_pads():
    return {v: on(p, vehicle=v) for v, p in PADS.items()}


def test_every_body_on_its_pad_arms():
    assert prearm.prearm_reasons(LIMITS, PADS, on_pads()) == []
    near = on_pads()
    near["cf1"] = on((PADS["cf1"][0] + 0.8 * LIMITS.pad_tolerance_m, *PADS["cf1"][1:]))
    assert prearm.prearm_reasons(LIMITS, PADS, near) == []


def test_two_swapped_bodies_are_named_with_the_likely_cause():
    states = on_pads()
    states["cf1"], states["cf2"] = on(PADS["cf2"]), on(PADS["cf1"], vehicle="cf2")
    reasons = prearm.prearm_reasons(LIMITS, PADS, states)
    assert len(reasons) == 2
    assert reasons[0].startswith("cf1: mocap body at [0.00, 0.00, 0.00] is 0.50 m from its pad")
    assert "on cf2's pad" in reasons[0] and "swapped" in reasons[0]


def test_an_unseen_or_misplaced_body_and_a_y_up_world_refuse():
    states = on_pads()
    states["cf3"] = None
    states["cf2"] = on((0.0, 0.0, 0.0), vehicle="cf2", valid=False)
    reasons = prearm.prearm_reasons(LIMITS, PADS, states)
    assert [r.split(":")[0] for r in reasons] == ["cf2", "cf3"]
    assert all("not seen by mocap" in r for r in reasons)
    y_up = {v: on((p[0], p[2], p[1]), vehicle=v) for v, p in PADS.items()}  # y and z exchanged
    assert any("world frame z up" in r for r in prearm.prearm_reasons(LIMITS, PADS, y_up))


def test_a_body_not_defined_z_up_is_refused():
    states = on_pads()
    states["cf2"] = on(PADS["cf2"], rolled(90.0), vehicle="cf2")
    reasons = prearm.prearm_reasons(LIMITS, PADS, states)
    assert reasons == [
        "cf2: mocap body z is 90 deg from world z on the pad (limit 10); "
        "is the rigid body defined z up?"
    ]
    states["cf2"] = on(PADS["cf2"], rolled(0.5 * LIMITS.max_tilt_deg), vehicle="cf2")
    assert prearm.prearm_reasons(LIMITS, PADS, states) == []


def test_the_mocap_yaw_must_agree_with_the_onboard_yaw_once_known():
    states = on_pads()
    states["cf1"] = on(PADS["cf1"], yawed(90.0))
    assert prearm.prearm_reasons(LIMITS, PADS, states) == []  # onboard yaw unknown
    reasons = prearm.prearm_reasons(LIMITS, PADS, states, {"cf1": 0.0, "cf2": math.nan})
    assert len(reasons) == 1 and "mocap yaw 90 deg but onboard yaw 0 deg" in reasons[0]
    assert "x axis" in reasons[0]
    # agreement across the +-180 deg seam
    states["cf1"] = on(PADS["cf1"], yawed(179.0))
    assert prearm.prearm_reasons(LIMITS, PADS, states, {"cf1": math.radians(-179.0)}) == []


def test_yaw_of_a_quaternion():
    assert prearm.yaw_rad(yawed(30.0)) == pytest.approx(math.radians(30.0))
    assert prearm.yaw_rad(yawed(-120.0)) == pytest.approx(math.radians(-120.0))


def ramp(late_per_s: float, rate_hz: float, span_s: float = 1.0, t0: float = 3.0):
    """TimingStats samples every 0.1 s: cumulative late ticks at ``late_per_s``."""
    return [(t0 + 0.1 * k, int(late_per_s * 0.1 * k)) for k in range(int(span_s / 0.1) + 1)]


def test_take_off_timing_names_each_controller_that_does_not_keep_its_rate():
    rates = {"cf1": 400.0, "cf2": 400.0, "cf3": 200.0}
    kept = {"cf1": ramp(40.0, 400.0), "cf2": ramp(0.0, 400.0), "cf3": ramp(20.0, 200.0)}
    assert prearm.timing_reasons(LIMITS, rates, kept) == []
    late = dict(kept, cf2=ramp(200.0, 400.0))  # half of its ticks late
    reasons = prearm.timing_reasons(LIMITS, rates, late)
    assert reasons == ["cf2: 50% of its 400 Hz ticks late"]
    short = dict(kept, cf3=ramp(20.0, 200.0, span_s=0.5))
    assert prearm.timing_reasons(LIMITS, rates, short) == [
        "cf3: its controller's timing not measured yet"
    ]
    restarted = dict(kept, cf1=[(3.0, 50), (4.0, 2)])  # its controller process restarted
    assert "not measured" in prearm.timing_reasons(LIMITS, rates, restarted)[0]
    assert "not measured" in prearm.timing_reasons(LIMITS, rates, {})[0]


def test_the_timing_check_keeps_the_late_and_the_unmeasured_apart():
    rates = {"cf1": 400.0, "cf2": 200.0}
    check = prearm.timing_check(LIMITS, rates, {"cf1": ramp(200.0, 400.0)})
    assert not check.kept and list(check.late) == ["cf1"] and check.unmeasured == ("cf2",)
    assert check.late_lines() == ["cf1: 50% of its 400 Hz ticks late"]
    fine = prearm.timing_check(LIMITS, rates, {"cf1": ramp(0.0, 400.0), "cf2": ramp(0.0, 200.0)})
    assert fine.kept and fine.reasons() == []
