"""The pure per-tick core (groundstation.loop): ticker, modes, vehicle and radio loops, the
landing that leaves the stack first, and the link process's guard."""

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from groundstation import compose
from groundstation.config import load_config
from groundstation.control.reference import ReferenceTable
from groundstation.loop.descent import LandingReference
from groundstation.loop.link_guard import (
    HANDED_BACK,
    GuardSettings,
    LinkGuard,
    Sent,
    guided_command,
)
from groundstation.loop.modes import control_mode, on_floor
from groundstation.loop.radio_loop import PhaseView, RadioLoop
from groundstation.loop.ticker import Ticker
from groundstation.loop.vehicle_loop import Observation, VehicleLoop

CFG = load_config(Path(__file__).parents[1] / "processes" / "configs" / "short_istack.toml")
LEVEL = (0.0, 0.0, 0.0, 1.0)


def test_ticker_counts_overruns_and_skipped_ticks():
    t = Ticker(0.0025, now_s=0.0011)
    assert t.next_s == pytest.approx(0.0025)
    t.start(0.0026)
    assert not t.finish(0.0040)  # handed to the link within its period
    assert t.late == 0 and t.next_s == pytest.approx(0.005)
    t.start(0.0051)
    assert t.finish(0.0080)  # handed after the deadline
    assert t.late == 1
    assert t.start(0.0151) == 3  # the ticks of 7.5, 10 and 12.5 ms were skipped
    assert t.late == 4 and t.skipped == 3 and t.tick_s == pytest.approx(0.015)
    t.finish(0.0155)
    assert t.next_s == pytest.approx(0.0175) and t.period_ms == pytest.approx(10.0)
    assert t.late_fraction == pytest.approx(4 / 6)  # 3 ticks run, 3 skipped


@pytest.mark.parametrize(
    ("phase", "fresh", "action", "failsafe", "mode"),
    [
        (None, False, None, "land", "idle"),
        ("connect", True, "ok", "land", "idle"),
        ("arm", True, "ok", "land", "zero"),
        ("takeoff", True, "ok", "land", "track"),
        ("trajectory", True, "warn", "land", "track"),
        ("trajectory", True, "hold", "land", "hold"),
        ("trajectory", True, "land", "cut", "descend"),
        ("trajectory", True, "cut", "land", "cut"),
        ("trajectory", True, None, "land", "descend"),
        ("trajectory", True, None, "cut", "cut"),
        ("trajectory", False, "ok", "land", "descend"),
        ("abort", True, "ok", "land", "descend"),
        ("disarm", True, None, "land", "zero"),
        ("arm", True, "cut", "land", "cut"),
    ],
)
def test_control_mode(phase, fresh, action, failsafe, mode):
    assert control_mode(phase, fresh, action, failsafe) == mode


def test_on_floor():
    assert on_floor((0, 0, 0.01), (0, 0, 0.05), 0.0)
    assert not on_floor((0, 0, 0.2), (0, 0, 0.0), 0.0)
    assert not on_floor((0, 0, 0.01), (0, 0, -0.6), 0.0)


def test_landing_leaves_sideways_at_height_then_descends():
    d = LandingReference(np.array([0.5, -0.2, 1.2]), np.array([0.3, 0.0]), 0.0, t0_s=10.0)
    held = d.sample(np.array([d.left_at_s + 5.0]))[0]
    assert held[:3] == pytest.approx([0.8, -0.2, 1.2]), "holds until its column is clear"
    d = dataclasses.replace(d, descend_from_s=d.left_at_s + 1.0)
    t = np.linspace(9.0, d.end_s + 1.0, 800)
    out = d.sample(t)
    leaving = t <= d.descending_from_s
    assert np.allclose(out[leaving, 2], 1.2), "no height is lost before the stack is left"
    assert out[-1, :3] == pytest.approx([0.8, -0.2, 0.0])
    assert np.all(np.diff(out[:, 2]) <= 1e-12) and np.all(np.diff(out[:, 0]) >= -1e-12)
    assert np.max(np.abs(out[:, 5])) == pytest.approx(0.3, rel=0.02)
    assert np.max(np.abs(out[:, 3])) == pytest.approx(0.3, rel=0.02)
    none = LandingReference(np.array([0.0, 0.0, 1.0]), np.zeros(2), 0.0, t0_s=0.0)
    assert none.leave_s == 0.0 and none.sample(np.array([0.0]))[0, 2] == pytest.approx(1.0)


class FakeController:
    """Stands in for VehicleController: records calls, returns hover."""

    def __init__(self):
        from groundstation.control.settings import ControllerSettings

        self.settings = ControllerSettings(variant="mpc")
        self.mass, self.gravity = 0.034, 9.81
        self.calls = []

    def initial_state(self):
        return None

    def step(self, state, own, neighbours, t_s, ref, deadline_ms=math.inf, measured_t_s=None):
        self.calls.append((t_s, np.array(ref), len(neighbours)))
        out = SimpleNamespace(u=np.r_[0.33, 0.0, 0.0, 0.0], status="ok", solve_ms=0.1,
                              a_model=np.array([0.0, 0.0, -2.0]), a_sigma=np.zeros(3),
                              plan=None)  # fmt: skip
        return state, out


def obs(z=1.0, t_s=10.0, vz=0.0, x=0.0, y=0.0):
    return Observation(t_s, np.array([x, y, z, 0.0, 0.0, vz, *LEVEL]))


@pytest.fixture
def loop():
    ctrl = FakeController()
    ref = compose.references(CFG)["cf1"]
    lp = VehicleLoop(ctrl, ReferenceTable.of(ref, dt=0.002), 0.0, "land", own_stale_s=0.15,
                     leave_xy=(0.4, 0.0))  # fmt: skip
    return lp, ctrl, ref


def test_loop_modes_follow_phase_and_action(loop):
    lp, ctrl, ref = loop
    assert not lp.tick(10.0, obs(), [], None, 0.0, False, None).send
    assert lp.tick(10.0, obs(), [], "arm", 5.0, True, "ok").thrust_n == 0.0
    tick = lp.tick(10.0, obs(), [obs().x], "trajectory", 5.0, True, "ok")
    assert tick.mode == "track" and tick.status == "ok" and tick.thrust_n == 0.33
    assert tick.hover_thrust_n == pytest.approx(0.034 * (9.81 + 2.0))
    _, sent, n = ctrl.calls[-1]
    assert n == 1 and np.allclose(sent[0], ref.sample(np.array([5.0]))[0], atol=1e-4)
    cut = lp.tick(10.01, obs(t_s=10.01), [], "trajectory", 5.0, True, "cut")
    assert cut.mode == "cut" and cut.thrust_n == 0.0 and cut.status == "failsafe"
    again = lp.tick(10.02, obs(t_s=10.02), [], "trajectory", 5.0, True, "ok")
    assert again.mode == "cut", "a cut in the air holds until the flight ends"
    assert lp.tick(10.03, obs(t_s=10.03), [], "done", 5.0, True, "ok").mode == "zero"


def test_loop_holds_where_the_hold_began(loop):
    lp, ctrl, _ = loop
    assert lp.tick(10.0, obs(z=0.8, x=0.1), [], "trajectory", 5.0, True, "hold").mode == "hold"
    lp.tick(10.1, obs(z=0.7, x=0.2, t_s=10.1), [], "trajectory", 5.0, True, "hold")
    ref = ctrl.calls[-1][1]
    assert np.allclose(ref[:, :3], [0.1, 0.0, 0.8]) and np.allclose(ref[:, 3:], 0.0)


def test_loop_leaves_the_stack_then_descends_and_cuts_on_the_floor(loop):
    lp, ctrl, _ = loop
    below = [obs(z=1.0).x]  # in its column: it must leave before descending
    tick = lp.tick(10.0, obs(z=1.2), below, "trajectory", 5.0, True, None)  # verdict lapsed
    assert tick.mode == "descend" and tick.status == "failsafe"
    ref = ctrl.calls[-1][1]
    assert ref[0, 2] == pytest.approx(1.2) and ref[-1, 0] > 0.0, "sideways first"
    assert lp.tick(10.1, obs(z=1.1, t_s=10.1), [], "trajectory", 5.0, True, "ok").mode == (
        "descend"
    ), "a descent, once started, holds"
    lp.tick(20.0, obs(z=1.1, t_s=20.0), [], "abort", 5.0, True, "ok")  # left, column clear
    landed = lp.tick(30.0, obs(z=0.01, t_s=30.0), [], "abort", 5.0, True, "ok")
    assert landed.mode == "cut" and landed.status == "ok", "the landing is over: no failsafe"
    later = lp.tick(30.1, obs(z=0.01, t_s=30.1), [], "abort", 5.0, True, "ok")
    assert later.mode == "cut" and later.status == "ok", "latched: every batch says so"
    assert lp.tick(31.0, obs(z=0.01, t_s=31.0), [], "abort", 5.0, True, "cut").status == (
        "ok"
    ), "a supervisor's cut of a landed vehicle changes nothing"
    lp.tick(32.0, obs(z=0.01, t_s=32.0), [], "done", 5.0, True, "ok")
    assert not lp.touched_down, "forgotten once the flight is over"


def test_a_vehicle_alone_in_its_column_lands_where_it_is(loop):
    """No second leave: a vehicle still over its pad (an abort in the climb) or out of the
    stack would be moved as far again from where it is (past the geofence, seen)."""
    lp, ctrl, _ = loop
    aside = [obs(z=1.2, y=0.4).x, obs(z=0.9, y=-0.4).x]  # neighbours, none in its column
    lp.tick(10.0, obs(z=0.6), aside, "abort", 5.0, True, "ok")
    ref = ctrl.calls[-1][1]
    assert np.allclose(ref[:, :2], 0.0) and ref[-1, 2] < 0.6, "straight down"
    above = VehicleLoop(FakeController(), lp.reference, 0.0, "land", own_stale_s=0.15,
                        leave_xy=(0.4, 0.0))  # fmt: skip
    above.tick(10.0, obs(z=0.6), [obs(z=0.9, x=0.1).x], "abort", 5.0, True, "ok")
    assert above.controller.calls[-1][1][-1, 0] > 0.0, "one above it: it leaves the column"


def test_a_landing_that_never_reaches_the_floor_ends_in_a_failsafe_cut(loop):
    lp, _, _ = loop
    lp.tick(10.0, obs(z=1.2), [], "abort", 5.0, True, "ok")
    lp.tick(20.0, obs(z=1.1, t_s=20.0), [], "abort", 5.0, True, "ok")
    held_up = lp.tick(200.0, obs(z=0.9, t_s=200.0), [], "abort", 5.0, True, "ok")
    assert held_up.mode == "cut" and held_up.status == "failsafe"


def test_loop_descends_only_once_nobody_is_below(loop):
    lp, ctrl, _ = loop
    below = obs(z=0.8, x=0.45).x  # where this vehicle's sideways move ends, lower
    lp.tick(10.0, obs(z=1.2), [obs(z=0.6).x, below], "abort", 5.0, True, "ok")  # stacked
    lp.tick(20.0, obs(z=1.2, x=0.4, t_s=20.0), [below], "abort", 5.0, True, "ok")
    ref = ctrl.calls[-1][1]
    assert np.allclose(ref[:, 2], 1.2), "holds its height while a vehicle is below"
    gone = obs(z=0.8, x=1.2).x
    lp.tick(20.1, obs(z=1.2, x=0.4, t_s=20.1), [gone], "abort", 5.0, True, "ok")
    lp.tick(21.0, obs(z=1.2, x=0.4, t_s=21.0), [gone], "abort", 5.0, True, "ok")
    assert ctrl.calls[-1][1][-1, 2] < 1.2, "descends once the column is clear"


def test_loop_does_not_solve_without_a_fresh_own_state(loop):
    lp, ctrl, _ = loop
    tick = lp.tick(10.2, obs(t_s=10.0), [], "trajectory", 5.0, True, "ok")
    assert tick.mode == "stale" and tick.send and not ctrl.calls


def test_guard_takes_a_vehicle_whose_loop_has_no_state_at_once():
    g = guard()
    g.command_arrived("cf1", 0.99, 0.38, 0.38)
    g.command_arrived("cf1", 1.0, 0.0, 0.0, "stale")
    stale = Sent(0.0, (0.0, 0.0, 0.0), "failsafe", "stale")
    out = g.decide("cf1", 1.0, stale, (0.9, obs().x), [], "trajectory", "ok")
    assert out.mode == "blind" and out.thrust_n == pytest.approx(0.92 * 0.38)
    assert g.vehicles["cf1"].latched == "takeover"


STALE = Sent(0.0, (0.0, 0.0, 0.0), "failsafe", "stale")


def _stale_takeover(g, t_s):
    g.command_arrived("cf1", t_s, 0.0, 0.0, "stale")
    return g.decide("cf1", t_s, STALE, None, [], "trajectory", "ok")


def _resume(g, t_s):
    g.command_arrived("cf1", t_s, 0.38, 0.38)
    return g.decide("cf1", t_s, CMD, (t_s, obs(t_s=t_s).x), [], "trajectory", "ok")


def test_guard_hands_a_young_stale_takeover_back_when_the_state_returns():
    """A gap of a few mocap frames is a transient: the controller flies the vehicle again
    when it has a state within stale_resume_s, at most max_stale_resumes times."""
    g = guard(stale_resume_s=0.25, max_stale_resumes=2)
    g.command_arrived("cf1", 0.99, 0.38, 0.38)
    assert _stale_takeover(g, 1.0).mode == "blind"
    assert _resume(g, 1.2) is CMD and g.vehicles["cf1"].latched == ""
    assert any(e.startswith(HANDED_BACK) for e in g.vehicles["cf1"].events)
    assert _stale_takeover(g, 2.0).mode == "blind"
    assert _resume(g, 2.1) is CMD
    assert _stale_takeover(g, 3.0).mode == "blind"
    assert _resume(g, 3.1).mode != "forward", "the third takeover stays: resumes used up"
    assert g.vehicles["cf1"].latched == "takeover"


def test_guard_keeps_an_old_stale_takeover_and_a_silent_controllers():
    g = guard(stale_resume_s=0.25)
    g.command_arrived("cf1", 0.99, 0.38, 0.38)
    _stale_takeover(g, 1.0)
    assert _resume(g, 1.3).mode in ("blind", "takeover"), "0.3 s: too late to hand back"
    assert _resume(g, 1.31).mode in ("blind", "takeover"), "and latched for good"
    g2 = guard(stale_resume_s=0.25)
    g2.command_arrived("cf1", 1.0, 0.38, 0.38)
    assert g2.decide("cf1", 1.15, None, (1.15, obs(t_s=1.15).x), [], "trajectory", "ok").mode \
        == "takeover"  # fmt: skip
    assert _resume(g2, 1.2).mode == "takeover", "a stall is not a stale state: latched"


def test_radio_loop_steps_every_vehicle_with_fresh_neighbours():
    a, b = FakeController(), FakeController()
    refs = compose.references(CFG)
    loops = {v: VehicleLoop(c, ReferenceTable.of(refs[v]), 0.0, "land", 0.15)
             for v, c in (("cf1", a), ("cf2", b))}  # fmt: skip
    team = RadioLoop(loops)
    seen = {"cf1": obs(t_s=10.0), "cf2": obs(z=0.8, t_s=10.0), "cf3": obs(z=0.6, t_s=9.0)}
    out = team.tick(10.01, seen, PhaseView("trajectory", 5.0, True), lambda v: "ok")
    assert [c.vehicle for c in out] == ["cf1", "cf2"]
    assert a.calls[-1][2] == 1 and b.calls[-1][2] == 1, "cf3's state is too old to be used"
    assert out[0].state_t_s == 10.0


def guard(**kw):
    s = GuardSettings(takeover_s=0.1, **kw)
    return LinkGuard(["cf1", "cf2"], s, {"cf1": 0.0, "cf2": 0.0}, 0.0,
                     {"cf1": 0.33, "cf2": 0.33})  # fmt: skip


CMD = Sent(0.4, (0.1, 0.0, 0.0), "ok", "track")


def test_guard_forwards_and_cuts_on_the_supervisor_or_the_controller():
    g = guard()
    g.command_arrived("cf1", 1.0, 0.5, 0.4)
    assert g.decide("cf1", 1.0, CMD, (1.0, obs().x), [], "trajectory", "ok") is CMD
    assert g.decide("cf1", 1.0, CMD, (1.0, obs().x), [], "connect", None) is CMD
    assert g.decide("cf1", 1.001, CMD, (1.0, obs().x), [], "trajectory", "cut").mode == "cut"
    later = g.decide("cf1", 1.002, CMD, (1.0, obs().x), [], "trajectory", "ok")
    assert later.mode == "cut" and later.thrust_n == 0.0, "a cut is latched"
    g.command_arrived("cf2", 1.0, 0.5, 0.0)
    own = Sent(0.0, (0.0, 0.0, 0.0), "failsafe", "cut")
    assert g.decide("cf2", 1.0, own, None, [], "trajectory", "ok").mode == "cut"
    resumed = g.decide("cf2", 2.0, CMD, (2.0, obs().x), [], "trajectory", "ok")
    assert resumed.mode == "cut", "a controller that resumes cannot re-thrust a cut vehicle"
    assert g.decide("cf2", 3.0, None, None, [], "done", "ok").mode == "zero"
    assert guard(failsafe="cut").decide("cf1", 0.0, CMD, None, [], "trajectory", None).mode == (
        "cut"
    )


def test_guard_takes_over_a_lost_controller_holds_until_the_column_is_clear_then_lands():
    g = guard()
    g.command_arrived("cf1", 1.0, 0.38, 0.38)
    g.controller_lost()
    x = obs(z=1.0).x
    below = np.array([0.05, 0.0, 0.8, 0, 0, 0, *LEVEL])
    first = g.decide("cf1", 1.001, None, (1.0, x), [below], "trajectory", "ok")
    assert first.mode == "takeover" and first.thrust_n == pytest.approx(0.38, rel=0.01)
    z_ref = g.vehicles["cf1"].z_ref_m
    g.decide("cf1", 1.5, None, (1.5, x), [below], "trajectory", "ok")
    assert g.vehicles["cf1"].z_ref_m == pytest.approx(z_ref), "holds while a vehicle is below"
    clear = np.array([0.5, 0.0, 0.8, 0, 0, 0, *LEVEL])
    g.decide("cf1", 1.6, None, (1.6, x), [clear], "trajectory", "ok")
    g.decide("cf1", 2.0, None, (2.0, x), [clear], "trajectory", "ok")
    assert g.vehicles["cf1"].z_ref_m < z_ref - 0.05, "descends once the column is clear"
    resumed = g.decide("cf1", 2.1, CMD, (2.1, x), [clear], "trajectory", "ok")
    assert resumed.mode == "takeover", "the guard's descent is latched"
    landed = g.decide("cf1", 5.0, None, (5.0, obs(z=0.01).x), [clear], "trajectory", "ok")
    assert landed.mode == "cut"


def test_guard_descends_blind_without_a_state_then_cuts():
    g = guard(blind_window_s=0.5)
    g.command_arrived("cf1", 1.0, 0.5, 0.5)
    blind = g.decide("cf1", 1.2, None, None, [], "trajectory", "ok")
    assert blind.mode == "blind" and blind.thrust_n == pytest.approx(0.92 * 0.5)
    assert blind.rates == (0.0, 0.0, 0.0)
    assert g.decide("cf1", 1.6, None, None, [], "trajectory", "ok").mode == "blind"
    assert g.decide("cf1", 1.75, None, None, [], "trajectory", "ok").mode == "cut"


def test_guard_restarted_mid_flight_forwards_instead_of_cutting():
    g = guard()  # a restarted link process: its silence counts from its start (t = 0)
    assert g.decide("cf1", 0.05, None, None, [], "trajectory", "ok") is None
    g.command_arrived("cf1", 0.06, 0.5, 0.5)
    assert g.decide("cf1", 0.06, CMD, (0.06, obs().x), [], "trajectory", "ok") is CMD


def test_guard_on_the_floor_sends_zero_not_a_descent():
    g = guard()
    g.command_arrived("cf1", 1.0, 0.33, 0.2)
    out = g.decide("cf1", 1.5, None, (1.5, obs(z=0.0).x), [], "takeoff", "ok")
    assert out.mode == "zero" and g.vehicles["cf1"].latched == ""


def test_guided_command_levels_and_corrects_height():
    s = GuardSettings()
    tilted = np.array([0, 0, 1.0, 0, 0, 0, math.sin(0.1), 0.0, 0.0, math.cos(0.1)])  # roll 0.2
    mass, bounds = 0.33 / 9.81, (0.2, 0.43)
    thrust, rates = guided_command(tilted, 1.0, 0.0, 0.33, mass, bounds, s)
    assert rates[0] == pytest.approx(-s.k_level * 0.2, rel=1e-6) and rates[1] == 0.0
    assert thrust > 0.33, "tilted: more thrust for the same lift"
    low, _ = guided_command(obs(z=0.9).x, 1.0, 0.0, 0.33, mass, bounds, s)
    high, _ = guided_command(obs(z=1.1).x, 1.0, 0.0, 0.33, mass, bounds, s)
    assert low > 0.33 > high
    assert low == pytest.approx(0.33 + mass * s.kp_z * 0.1)
    floor, _ = guided_command(obs(z=3.0).x, 1.0, 0.0, 0.33, mass, bounds, s)
    assert floor == bounds[0], "within its bounds"


def test_guard_leaves_the_stack_sideways_before_descending_and_lands_through_a_disarm():
    """In a stack (cf2 below) the guard moves cf1 sideways by its leave offset first; a
    standby's fresh guard that takes cf1 again out there (no vehicle above or below it any
    more) does not move it a second time."""
    s = GuardSettings(takeover_s=0.1)
    below = [obs(z=0.8).x]

    def fresh_guard():
        g = LinkGuard(["cf1"], s, {"cf1": 0.0}, 0.0, {"cf1": 0.33},
                      leave_xy={"cf1": (0.4, 0.0)})  # fmt: skip
        g.command_arrived("cf1", 1.0, 0.33, 0.33)
        g.controller_lost()
        return g

    g = fresh_guard()
    first = g.decide("cf1", 1.0, None, (1.0, obs(z=1.0).x), below, "trajectory", "ok")
    assert first.mode == "takeover" and first.rates[1] > 0.0, "pitches towards +x"
    z_ref = g.vehicles["cf1"].z_ref_m
    g.decide("cf1", 2.0, None, (2.0, obs(z=1.0, x=0.2).x), below, "trajectory", "ok")
    assert g.vehicles["cf1"].z_ref_m == pytest.approx(z_ref), "no descent before it has left"
    g.decide("cf1", 3.0, None, (3.0, obs(z=1.0, x=0.39).x), below, "trajectory", "ok")
    g.decide("cf1", 4.0, None, (4.0, obs(z=1.0, x=0.4).x), below, "disarm", "ok")
    assert g.vehicles["cf1"].z_ref_m < z_ref, "descends once out of the stack"
    still = g.decide("cf1", 4.5, None, (4.5, obs(z=0.8, x=0.4).x), below, "done", "ok")
    assert still.mode == "takeover" and still.thrust_n > 0.0, "a disarm never cuts it mid-air"
    again = fresh_guard()
    out_there = obs(z=1.0, x=0.4).x
    second = again.decide("cf1", 5.0, None, (5.0, out_there), below, "trajectory", "ok")
    assert second.mode == "takeover" and abs(second.rates[1]) < 0.05, "no second move"
    assert again.vehicles["cf1"].xy_ref == pytest.approx((0.4, 0.0))
    assert again.vehicles["cf1"].left


def test_blind_a_vehicle_above_another_holds_instead_of_sinking_onto_it():
    g = guard()
    for v, hover in (("cf1", 0.38), ("cf2", 0.5)):
        g.command_arrived(v, 1.0, hover, hover)
    above, below = obs(z=1.0, t_s=0.9).x, obs(z=0.8, t_s=0.9).x
    top = g.decide("cf1", 1.2, None, (0.9, above), [below], "trajectory", "ok")
    bottom = g.decide("cf2", 1.2, None, (0.9, below), [above], "trajectory", "ok")
    assert top.mode == bottom.mode == "blind"
    assert top.thrust_n == pytest.approx(0.38) and bottom.thrust_n == pytest.approx(0.92 * 0.5)


def test_the_guard_trusts_no_hover_thrust_beyond_the_weight_without_a_vehicle_above():
    """Downwash needs a vehicle above: without one the guard flies at most free_hover_max of
    the weight, and any hover thrust is held within hover_band of the weight."""
    g, s = guard(), GuardSettings()
    g.command_arrived("cf1", 1.0, 0.6, 0.6)
    alone = g.decide("cf1", 1.2, None, (0.9, obs().x), [], "trajectory", "ok")
    assert alone.thrust_n == pytest.approx(0.92 * s.free_hover_max * 0.33)
    g.command_arrived("cf2", 1.0, 5.0, 0.6)
    assert g.vehicles["cf2"].hover_thrust_n == pytest.approx(s.hover_band[1] * 0.33)
    g.command_arrived("cf2", 1.0, 0.01, 0.6)
    assert g.vehicles["cf2"].hover_thrust_n == pytest.approx(s.hover_band[0] * 0.33)


def test_a_resting_vehicle_lifts_off_gently(loop):
    lp, ctrl, _ = loop
    ctrl.step = lambda *a, **k: (None, SimpleNamespace(
        u=np.r_[0.62, 0.0, 0.0, 0.0], status="ok", solve_ms=0.1, a_model=np.zeros(3),
        a_sigma=np.zeros(3), plan=None))  # fmt: skip
    on_floor = lp.tick(10.0, obs(z=0.0), [], "takeoff", 9.0, True, "ok")
    assert on_floor.thrust_n == pytest.approx(1.3 * 0.034 * 9.81)
    later = lp.tick(10.2, obs(z=0.0, t_s=10.2), [], "takeoff", 9.0, True, "ok")
    assert later.thrust_n == pytest.approx(1.5 * 0.034 * 9.81), "the limit ramps up"
    flying = lp.tick(10.3, obs(z=0.2, t_s=10.3), [], "takeoff", 9.0, True, "ok")
    assert flying.thrust_n == pytest.approx(0.62)


@pytest.mark.parametrize(
    "believed, needed, above",
    [(1.82, 1.0, False), (1.0, 1.3, True), (1.73, 1.73, True), (0.5, 1.0, False)],
    ids=["believed-too-high", "believed-too-low", "bottom-of-a-tight-stack", "below-the-band"],
)
def test_a_guided_descent_lands_whatever_hover_thrust_it_was_left(believed, needed, above):
    """The guard flies the hover thrust its controller last sent, which can be wrong: one of
    1.82 x the weight at lift-off, under the band floor of 0.6 x that hover thrust, lifted a
    vehicle to 3.75 m in a dry-run before the geofence cut it. A vertical point mass needing
    ``needed`` x its weight (downwash from a vehicle 0.4 m above when ``above``) is taken
    over 0.2 m up and rising at 0.3 m/s: it lands and is cut on the floor, never more than
    0.3 m above where it was taken over, touching down below 1.2 m/s (cut within 5 cm of the
    floor, it falls the rest)."""
    mass, dt = 0.034, 0.0025
    weight = mass * 9.81
    g = LinkGuard(["cf1"], GuardSettings(takeover_s=0.1), {"cf1": 0.0}, 0.0, {"cf1": weight})
    g.command_arrived("cf1", 1.0, believed * weight, 0.4)
    g.controller_lost()
    z, vz, t, top, touchdown = 0.2, 0.3, 1.0, 0.2, None
    for _ in range(int(45.0 / dt)):
        others = [obs(z=z + 0.4).x] if above else []
        out = g.decide("cf1", t, None, (t, obs(z=z, vz=vz, t_s=t).x), others, "trajectory", "ok")
        if out.mode == "cut":
            break
        vz += (out.thrust_n - needed * weight) / mass * dt
        z += vz * dt
        if z <= 0.0:
            touchdown = vz if touchdown is None else touchdown
            z, vz = 0.0, max(vz, 0.0)
        top, t = max(top, z), t + dt
    assert out.mode == "cut" and z <= 0.05, "cut on the floor (within on_floor's 5 cm)"
    assert top < 0.5
    fall = math.sqrt(vz * vz + 2.0 * 9.81 * z)
    assert (fall if touchdown is None else -touchdown) < 1.2, "touches down below 1.2 m/s"


@pytest.mark.parametrize("delay_s", [0.0, 0.04, 0.08])
def test_a_guided_vehicle_leaving_the_downwash_does_not_climb_on_the_thrust_it_left(delay_s):
    """The bottom vehicle of a stack holds 1.35 x its weight under the jet of the one above;
    taken over, it moves out of the column and the jet's push goes in 0.3 s. A vertical
    point mass behind a 50 ms motor lag and ``delay_s`` of radio and mocap delay: the
    guard's observer follows the holding thrust down, so the vehicle rises less than 0.16 m
    (the thrust it was left, held, lifted it 0.22-0.29 m in the two-stack), settles
    within 3 cm of where it was taken over (held there: a vehicle below) with its thrust near
    its weight, and does not oscillate."""
    mass, dt, tau = 0.034, 0.0025, 0.05
    weight = mass * 9.81
    g = LinkGuard(["cf3"], GuardSettings(takeover_s=0.1), {"cf3": 0.0}, 0.0, {"cf3": weight})
    g.command_arrived("cf3", 1.0, 1.35 * weight, 1.35 * weight)
    g.controller_lost()
    z, vz, applied, t, top = 0.75, 0.0, 1.35 * weight, 1.0, 0.75
    pending, thrusts = [], []
    for _ in range(int(4.0 / dt)):
        push = 0.35 * weight * min(max(1.0 - (t - 1.1) / 0.3, 0.0), 1.0)
        seen = obs(z=z, vz=vz, t_s=t).x
        others = [obs(z=1.05, x=0.0 if t < 1.4 else 0.35).x, obs(z=0.3).x]  # above; below
        out = g.decide("cf3", t + delay_s, None, (t + delay_s, seen), others, "trajectory", "ok")
        pending.append((t + delay_s, out.thrust_n))
        while pending and pending[0][0] <= t:
            command = pending.pop(0)[1]
        if t >= 1.0 + delay_s:
            applied += (command - applied) * dt / tau
        vz += (applied - push - weight) / mass * dt  # the jet pushes down
        z += vz * dt
        top, t = max(top, z), t + dt
        thrusts.append(out.thrust_n)
    assert out.mode == "takeover", "held: a vehicle below it"
    assert top - 0.75 < 0.16
    assert abs(z - 0.75) < 0.03
    assert g.vehicles["cf3"].hold_n == pytest.approx(weight, rel=0.03)
    tail = np.asarray(thrusts[-int(1.0 / dt):])
    assert np.ptp(tail) < 0.05 * weight, "settled, not oscillating"


def test_blind_the_guard_levels_a_vehicle_it_last_saw_tilted():
    """Zero body rates hold a tilt in rate mode (the vehicle then accelerates sideways); the
    blind rates dead-reckon the levelling from the last attitude seen: a vehicle whose rate
    loop follows them is within 1 degree of level after 0.5 s."""
    g = guard()
    g.command_arrived("cf1", 1.0, 0.33, 0.33)
    roll = 0.3
    seen = np.array([0, 0, 1.0, 0, 0, 0, math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2)])
    t, dt, tilt = 1.2, 0.0025, roll
    while t < 1.2 + 0.5:
        out = g.decide("cf1", t, None, (0.9, seen), [], "trajectory", "ok")
        assert out.mode == "blind"
        tilt += out.rates[0] * dt
        t += dt
    assert abs(tilt) < 0.06 * roll  # e^(-k_level 0.5 s) = 5 %; zero rates leave all of it
    assert g.decide("cf1", t, None, None, [], "trajectory", "ok").rates == (0.0, 0.0, 0.0)


def test_blind_a_vehicle_above_another_is_not_cut_onto_it_before_the_hold_ends():
    """Past the blind window a vehicle nobody is under is cut; one still above another (as
    last seen, against the other's newest state) holds on until blind_hold_s, and is cut at
    once when the one below has left its column."""
    g = guard(blind_window_s=0.5, blind_hold_s=2.0)
    for v in ("cf1", "cf2"):
        g.command_arrived(v, 1.0, 0.38, 0.38)  # under 1.2 x the weight: trusted as it is
    above, below = obs(z=1.0, t_s=0.9).x, obs(z=0.8, t_s=0.9).x
    g.decide("cf1", 1.2, None, (0.9, above), [below], "trajectory", "ok")
    g.decide("cf2", 1.2, None, (0.9, below), [above], "trajectory", "ok")
    assert g.decide("cf2", 1.8, None, (0.9, below), [above], "trajectory", "ok").mode == "cut"
    held = g.decide("cf1", 1.8, None, (0.9, above), [below], "trajectory", "ok")
    assert held.mode == "blind" and held.thrust_n == pytest.approx(0.38)
    assert g.decide("cf1", 3.1, None, (0.9, above), [below], "trajectory", "ok").mode == "blind"
    assert g.decide("cf1", 3.3, None, (0.9, above), [below], "trajectory", "ok").mode == "cut"
    g2 = guard(blind_window_s=0.5, blind_hold_s=2.0)
    g2.command_arrived("cf1", 1.0, 0.38, 0.38)
    g2.decide("cf1", 1.2, None, (0.9, above), [below], "trajectory", "ok")
    left = obs(z=0.8, x=0.5, t_s=1.7).x  # the one below has moved out of the column
    assert g2.decide("cf1", 1.6, None, (0.9, above), [left], "trajectory", "ok").mode == "blind"
    assert g2.decide("cf1", 1.8, None, (0.9, above), [left], "trajectory", "ok").mode == "cut"


def test_a_vehicle_that_fell_to_the_floor_is_cut_and_never_lifts_off_again(loop):
    """Tracking a reference in the air, the vehicle tumbles (tilted 90 deg), falls (4 m/s)
    and rests on the floor: it crashed, so the loop cuts it, latched for the rest of the
    flight. Pushed down level, it would fly back (tests/integration/test_l1_saturation.py)."""
    lp, _, _ = loop
    assert lp.tick(10.0, obs(z=1.0), [], "trajectory", 5.0, True, "ok").mode == "track"
    rolled = obs(z=0.7, t_s=10.05)
    rolled.x[6:10] = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))
    assert lp.tick(10.05, rolled, [], "trajectory", 5.0, True, "ok").mode == "track"
    assert lp.tick(10.1, obs(z=0.4, vz=-4.0, t_s=10.1), [], "trajectory", 5.0, True,
                   "ok").mode == "track"  # fmt: skip
    down = lp.tick(10.3, obs(z=0.0, t_s=10.3), [], "trajectory", 5.0, True, "ok")
    assert down.mode == "cut" and down.thrust_n == 0.0 and down.status == "failsafe"
    again = lp.tick(11.0, obs(z=0.0, t_s=11.0), [], "trajectory", 5.0, True, "ok")
    assert again.mode == "cut" and again.thrust_n == 0.0


def test_a_level_vehicle_pushed_onto_the_floor_is_not_a_crash(loop):
    lp, _, _ = loop
    lp.tick(10.0, obs(z=1.0), [], "trajectory", 5.0, True, "ok")
    lp.tick(10.1, obs(z=0.4, vz=-4.0, t_s=10.1), [], "trajectory", 5.0, True, "ok")
    assert lp.tick(10.3, obs(z=0.0, t_s=10.3), [], "trajectory", 5.0, True, "ok").mode == "track"


def test_a_slow_landing_on_a_reference_in_the_air_is_not_a_fall(loop):
    """A guided landing (another's doing, e.g. the link guard's) sinks at 0.25 m/s and drops
    under 1 m/s from 5 cm: the loop, back on a fresh state, does not take it for a fall; nor
    does a take-off from the floor."""
    lp, _, _ = loop
    assert lp.tick(10.0, obs(z=0.0), [], "takeoff", 9.0, True, "ok").mode == "track"
    lp.tick(10.5, obs(z=0.5, t_s=10.5), [], "trajectory", 5.0, True, "ok")
    lp.tick(11.0, obs(z=0.2, vz=-0.25, t_s=11.0), [], "trajectory", 5.0, True, "ok")
    lp.tick(11.5, obs(z=0.03, vz=-0.99, t_s=11.5), [], "trajectory", 5.0, True, "ok")
    assert lp.tick(11.6, obs(z=0.0, t_s=11.6), [], "trajectory", 5.0, True, "ok").mode == "track"


class AdvancingController(FakeController):
    """A FakeController whose step returns a new controller state (a count of its steps)."""

    def initial_state(self):
        return 0

    def step(self, state, own, neighbours, t_s, ref, deadline_ms=math.inf, measured_t_s=None):
        _, out = super().step(state, own, neighbours, t_s, ref, deadline_ms, measured_t_s)
        return state + 1, out


def test_a_rehearsing_loop_solves_the_takeoff_on_the_pads_and_drops_the_result():
    """In ``arm`` (zero thrust) a loop built with ``rehearse`` runs the take-off's first solve
    from the pad state at every tick and keeps nothing of it: the command is still zero
    thrust, the controller state is the one it had; in ``connect`` it sends nothing and
    solves nothing; without ``rehearse`` (the simulator) ``arm`` solves nothing either."""
    ctrl = AdvancingController()
    ref = compose.references(CFG)["cf1"]
    table = ReferenceTable.of(ref, dt=0.002)
    pad = obs(z=0.0)
    lp = VehicleLoop(ctrl, table, 0.0, "land", own_stale_s=0.15, rehearse=True)
    idle = lp.tick(10.0, pad, [], "connect", 0.0, True, "ok")
    assert not idle.send and not idle.rehearsed and not ctrl.calls
    for k in range(3):
        tick = lp.tick(10.0 + 0.0025 * k, pad, [], "arm", 0.0, True, "ok")
        assert tick.mode == "zero" and tick.send and tick.rehearsed
        assert tick.thrust_n == 0.0 and tick.rates == (0.0, 0.0, 0.0)
        assert math.isnan(tick.hover_thrust_n)  # the link guard learns no hover thrust
    assert len(ctrl.calls) == 3 and lp.state == 0
    assert ctrl.calls[0][1][0, :3] == pytest.approx(table.sample(np.zeros(1))[0, :3])
    stale = lp.tick(11.0, pad, [], "arm", 0.0, True, "ok")  # the pad state 1 s old
    assert stale.rehearsed and len(ctrl.calls) == 3
    plain = VehicleLoop(AdvancingController(), table, 0.0, "land", own_stale_s=0.15)
    assert not plain.tick(10.0, pad, [], "arm", 0.0, True, "ok").rehearsed
    assert not plain.controller.calls


def test_a_controller_cutting_its_landed_vehicle_is_no_failsafe_but_in_the_air_it_is():
    """The cut that ends a landing its controller flew (status ok: the loop says it ended
    on the floor) is logged as ``landed: ...`` (the link process then publishes no
    vehicle_cut and the flight report lists no failsafe); any other cut by the controller
    (status failsafe) is ``cut by its controller``."""
    from groundstation.flight_report import first_failsafes
    from groundstation.loop.link_guard import LANDED

    g = guard()
    g.command_arrived("cf1", 1.0, 0.0, 0.3)
    landed = Sent(0.0, (0.0, 0.0, 0.0), "ok", "cut")
    assert g.decide("cf1", 1.0, landed, (0.95, obs(z=0.06).x), [], "abort", "ok").mode == "cut"
    assert g.vehicles["cf1"].events == [f"{LANDED}motors off by its controller"]
    g.command_arrived("cf2", 1.0, 0.0, 0.3)
    own = Sent(0.0, (0.0, 0.0, 0.0), "failsafe", "cut")
    g.decide("cf2", 1.0, own, (1.0, obs(z=0.01).x), [], "abort", "ok")
    assert g.vehicles["cf2"].events == ["cut by its controller"]
    events = [SimpleNamespace(t_s=1.0, kind="link_failsafe", vehicle=v, source="link-radio_a",
                              detail=g.vehicles[v].events[0]) for v in ("cf1", "cf2")]  # fmt: skip
    assert list(first_failsafes(events)) == ["cf2"]
