"""The flight sequence: the nominal flight, aborts from every phase, controller modes."""

import numpy as np
import pytest

from groundstation import sequence as sq
from groundstation.config import load_config
from groundstation.control.reference import team_references

CFG = load_config("config/tight_istack.toml")
REF = team_references(CFG)["cf2"]
PLAN = sq.SequencePlan.from_reference(REF)


def run(plan, inputs_at, t_end=60.0, dt=0.01):
    """Advance from connect with ``inputs_at(t, state)``; return the transitions."""
    state, log = sq.start(0.0), []
    for t in np.arange(0.0, t_end, dt):
        state, tr = sq.advance(plan, state, inputs_at(float(t), state))
        log += tr
        if state.finished:
            break
    return state, log


def nominal(t, state):
    tau = t - state.reference_start_t_s
    landed = state.phase in ("land", "disarm") and tau >= PLAN.reference_s
    return sq.SequenceInputs(t_s=t, graph_ready=t > 1.0, verdict="ok", landed=landed)


def test_plan_phases_match_the_reference():
    assert PLAN.reference_s == pytest.approx(REF.duration_s)
    assert PLAN.takeoff_s == CFG.trajectory.takeoff_s


def test_nominal_flight_visits_every_phase_in_order():
    state, log = run(PLAN, nominal)
    phases = [tr.target for tr in log]
    assert phases == ["arm", "takeoff", "formation_hold", "trajectory", "land", "disarm", "done"]
    takeoff = next(tr for tr in log if tr.target == "takeoff")
    hold = next(tr for tr in log if tr.target == "formation_hold")
    assert hold.t_s - takeoff.t_s == pytest.approx(PLAN.takeoff_s, abs=0.011)
    assert state.reference_start_t_s == pytest.approx(takeoff.t_s)
    assert all(tr.reason for tr in log)


@pytest.mark.parametrize("phase", ["takeoff", "formation_hold", "trajectory", "land"])
def test_abort_in_the_air_descends_then_disarms(phase):
    def inputs(t, state):
        aborting = state.phase in (phase, "abort")
        landed = state.phase == "abort" and t - state.entered_t_s > 1.0
        return sq.SequenceInputs(t, True, "ok", landed, "ctrl-c" if aborting else "")

    state, log = run(PLAN, inputs)
    phases = [tr.target for tr in log]
    assert phases[-3:] == ["abort", "disarm", "done"]
    abort = next(tr for tr in log if tr.target == "abort")
    assert abort.source == phase and abort.reason == "ctrl-c"


@pytest.mark.parametrize("phase", ["connect", "arm"])
def test_abort_on_the_ground_ends_at_once(phase):
    def inputs(t, state):
        return sq.SequenceInputs(t, t > 0.5, "ok", False, "x" if state.phase == phase else "")

    state, log = run(PLAN, inputs)
    assert log[-1].source == phase and log[-1].target == "done"


@pytest.mark.parametrize("verdict", ["land", "stop", None])
def test_a_bad_or_missing_verdict_in_the_air_aborts(verdict):
    def inputs(t, state):
        v = verdict if state.phase == "trajectory" else "ok"
        return sq.SequenceInputs(t, True, v, state.phase == "abort", "")

    _, log = run(PLAN, inputs)
    abort = next(tr for tr in log if tr.target == "abort")
    assert abort.source == "trajectory" and ("verdict" in abort.reason)


def test_connect_waits_for_an_ok_verdict_and_times_out():
    plan = sq.SequencePlan(1.0, 1.0, 1.0, 1.0, connect_timeout_s=2.0)
    _, log = run(plan, lambda t, s: sq.SequenceInputs(t, True, "land"))
    assert [tr.target for tr in log] == ["done"] and "not ready" in log[0].reason


def test_an_abort_that_never_lands_is_bounded():
    def inputs(t, state):
        return sq.SequenceInputs(t, True, "ok", False, "x" if state.phase == "takeoff" else "")

    _, log = run(PLAN, inputs)
    disarm = next(tr for tr in log if tr.target == "disarm")
    assert "took over" in disarm.reason


def test_arm_waits_for_the_rates_and_never_takes_off_on_a_bad_verdict():
    """In ``arm`` the flight takes off once ``arm_s`` passed and the controllers keep their
    rates (``rates_kept``); a verdict other than ok or warn there ends the flight on the
    ground (it used to take off and abort in the air)."""
    t_kept = 5.0

    def slow_machine(t, state):
        return sq.SequenceInputs(t_s=t, graph_ready=True, verdict="ok", rates_kept=t >= t_kept)

    state, log = run(PLAN, slow_machine, t_end=8.0)
    takeoff = next(tr for tr in log if tr.target == "takeoff")
    assert takeoff.t_s == pytest.approx(t_kept, abs=0.011)
    for verdict in ("hold", "land", "stop", None):

        def bad(t, state, verdict=verdict):
            arming = state.phase == "arm" and t - state.entered_t_s > 0.2
            return sq.SequenceInputs(t_s=t, graph_ready=True,
                                     verdict=verdict if arming else "ok")  # fmt: skip

        state, log = run(PLAN, bad, t_end=5.0)
        assert [tr.target for tr in log] == ["arm", "done"], verdict
        assert "before take-off" in log[-1].reason
