"""The NMPC: tracking on the nominal model, warm starts, and safe commands on failure."""

import itertools

import numpy as np
import pytest

from groundstation.control.controller import VehicleController
from groundstation.control.mpc import STATUS_FAILED, STATUS_HOVER, STATUS_LATE, STATUS_OK
from groundstation.control.settings import ControllerSettings
from models import params
from models.integrators import rk4
from models.nominal import f_nom_np
from models.state import NX, POS, QUAT

MASS = 0.034
G = params.environment().gravity_m_s2
HOVER = np.r_[0.0, 0.0, 1.0, 0, 0, 0, 0, 0, 0, 1.0]


def make(mode="rti", clock=None, **kw):
    settings = ControllerSettings(variant="mpc", mode=mode, **kw)
    extra = {"clock": clock} if clock else {}
    # a 1 s command period: no deadline unless a test gives one
    return VehicleController("cf", settings, MASS, 1.0, compile_code=False, **extra)


def reference_to(ctrl, target):
    n = ctrl.settings.horizon_steps
    return np.tile(np.r_[target, 0, 0, 0], (n + 1, 1))


def fly(ctrl, x, target, seconds, dt=0.0025):
    state = ctrl.initial_state()
    f = lambda xx, uu: f_nom_np(xx, uu, MASS, G)  # noqa: E731
    log = []
    for k in range(int(seconds / dt)):
        state, out = ctrl.step(state, x, [], k * dt, reference_to(ctrl, target))
        assert np.all(np.isfinite(out.u))
        x = rk4(f, x, out.u, dt)
        x[QUAT] /= np.linalg.norm(x[QUAT])
        log.append((k * dt, x.copy(), out))
    return log


def test_one_metre_step_settles_within_5cm_in_under_1p5s():
    # every solve appears to take 0.1 ms: a loaded machine's stall is no late solve here
    log = fly(make(clock=StepClock(1e-4)), HOVER.copy(), np.r_[1.0, 0.0, 1.0], 2.5)
    err = np.array([np.linalg.norm(x[POS] - [1.0, 0.0, 1.0]) for _, x, _ in log])
    times = np.array([t for t, _, _ in log])
    outside = times[err > 0.05]
    assert outside.max() < 1.5
    assert all(out.status == STATUS_OK for _, _, out in log)


def test_converge_mode_reaches_the_tolerance_and_agrees_with_rti_at_a_fixed_point():
    ctrl = make(mode="converge", max_iterations=30, tolerance=1e-8, predict_delay=False)
    ref = reference_to(ctrl, np.r_[0.3, 0.0, 1.0])
    _, out = ctrl.step(ctrl.initial_state(), HOVER, [], 0.0, ref)
    assert out.status == STATUS_OK and 1 < out.iterations < 30
    # iterating RTI from the converged plan at the same time changes nothing
    rti = make(predict_delay=False)
    state = rti.initial_state()
    state = type(state)(out.plan, None, out.u)
    _, again = rti.step(state, HOVER, [], 0.0, ref)
    np.testing.assert_allclose(again.u, out.u, atol=1e-6)


def test_inputs_respect_the_bounds():
    log = fly(make(), HOVER.copy(), np.r_[3.0, 0.0, 2.0], 0.5)
    lo = np.r_[0.0, -np.array(ControllerSettings().rate_max_rad_s)]
    hi = np.r_[ControllerSettings().thrust_max_n, ControllerSettings().rate_max_rad_s]
    us = np.array([out.u for _, _, out in log])
    assert np.all(us >= lo - 1e-6) and np.all(us <= hi + 1e-6)
    assert np.any(np.isclose(us[:, 0], hi[0], atol=1e-4))  # saturated at some point


class StepClock:
    """A clock that advances a fixed amount at every reading [s]."""

    def __init__(self, step_s):
        self.ticks = itertools.count()
        self.step_s = step_s

    def __call__(self):
        return next(self.ticks) * self.step_s


def test_a_solve_over_its_deadline_returns_its_own_plan():
    ctrl = make(clock=StepClock(0.004))  # every solve appears to take 4 ms
    ref = reference_to(ctrl, np.r_[0.5, 0.0, 1.0])
    state, first = ctrl.step(ctrl.initial_state(), HOVER, [], 0.0, ref, deadline_ms=10.0)
    assert first.status == STATUS_OK
    moved = HOVER.copy()
    moved[POS] += [0.0, 0.0, -0.05]  # a newer state than the first plan was built on
    _, late = ctrl.step(state, moved, [], 0.0025, ref, deadline_ms=1.0)
    assert late.status == STATUS_LATE
    np.testing.assert_allclose(late.u, late.plan.input_at(0.0025 + late.solve_ms * 1e-3))
    assert late.plan is not first.plan and late.plan.t_s == 0.0025
    assert not np.allclose(late.u, first.plan.input_at(0.0025))


def test_without_a_plan_a_late_solve_flies_its_own_solution():
    ctrl = make(clock=StepClock(0.004))
    _, out = ctrl.step(
        ctrl.initial_state(), HOVER, [], 0.0, reference_to(ctrl, HOVER[POS]), deadline_ms=1.0
    )
    assert out.status == STATUS_LATE
    np.testing.assert_allclose(out.u, out.plan.inputs[0])


def test_a_failed_solve_without_a_plan_hovers():
    ctrl = make()
    bad = HOVER.copy()
    bad[POS.start] = np.nan
    _, out = ctrl.step(
        ctrl.initial_state(), bad, [], 0.0, reference_to(ctrl, HOVER[POS]), deadline_ms=10.0
    )
    assert out.status == STATUS_HOVER
    np.testing.assert_allclose(out.u, [MASS * G, 0, 0, 0])


def test_a_neighbour_with_an_unknown_state_is_left_out():
    settings = ControllerSettings(variant="dw_mpc")
    ctrl = VehicleController("cf", settings, MASS, 1.0, compile_code=False)
    above = np.r_[0, 0, 1.3, 0, 0, 0, 0, 0, 0, 1.0]
    broken = np.r_[0, 0, np.inf, np.zeros(NX - 3)]
    ref = reference_to(ctrl, HOVER[POS])
    _, with_broken = ctrl.step(ctrl.initial_state(), HOVER, [above, broken], 0.0, ref)
    _, alone = ctrl.step(ctrl.initial_state(), HOVER, [above], 0.0, ref)
    assert with_broken.status == STATUS_OK
    np.testing.assert_allclose(with_broken.u, alone.u)
    assert with_broken.a_model[2] < -1.0  # the vehicle above still pushes down


@pytest.mark.parametrize("bad", ["nan_state", "nan_reference"])
def test_bad_numbers_never_reach_the_command(bad):
    ctrl = make()
    ref = reference_to(ctrl, HOVER[POS])
    state, good = ctrl.step(ctrl.initial_state(), HOVER, [], 0.0, ref)
    x, nbs = HOVER.copy(), []
    if bad == "nan_state":
        x[2] = np.nan
    else:
        ref = ref.copy()
        ref[3, 0] = np.nan
    state, out = ctrl.step(state, x, nbs, 0.0025, ref)
    assert np.all(np.isfinite(out.u))
    assert out.status in (STATUS_FAILED, STATUS_HOVER)
    np.testing.assert_allclose(out.u, good.plan.input_at(0.0025))
    # the failed plan keeps running out; after the horizon the command is hover
    for k in range(2, 30):
        state, out = ctrl.step(state, x, nbs, k * 0.05, ref)
    assert out.status == STATUS_HOVER and np.all(np.isfinite(out.u))


def test_an_old_measurement_is_carried_forward_before_solving():
    """A state measured 20 ms ago while climbing at 1 m/s starts the plan 2 cm higher."""
    ctrl = make()
    climbing = HOVER.copy()
    climbing[5] = 1.0
    ref = reference_to(ctrl, HOVER[POS])
    state = ctrl.initial_state()
    _, late = ctrl.step(state, climbing, [], 0.02, ref, measured_t_s=0.0)
    _, now = ctrl.step(state, climbing, [], 0.0, ref, measured_t_s=0.0)
    first = lambda out: out.plan.states[0, 2]  # noqa: E731
    assert first(late) - first(now) == pytest.approx(0.02, abs=2e-3)


@pytest.mark.parametrize("estimate", [(0.0, 0.0, -40.0), (0.0, 0.0, 40.0), (30.0, -30.0, 0.0)])
def test_the_input_reference_with_the_l1_term_respects_the_bounds(estimate):
    from groundstation.control.l1 import L1State

    settings = ControllerSettings(variant="l1_mpc")
    ctrl = VehicleController("cf", settings, MASS, 1.0, compile_code=False)
    l1 = L1State(u_sigma=-np.asarray(estimate), t_s=0.0)  # an estimate no thrust can hold
    state = type(ctrl.initial_state())(None, l1, np.r_[MASS * G, 0, 0, 0])
    _, out = ctrl.step(state, HOVER, [], 0.0, reference_to(ctrl, HOVER[POS]), measured_t_s=0.0)
    lo, hi = ctrl.builder.input_bounds()
    u_ref = ctrl.mpc.io.arrays["u_ref"]
    assert np.all(u_ref >= lo) and np.all(u_ref <= hi)
    assert np.all(out.plan.inputs >= lo - 1e-9) and np.all(out.plan.inputs <= hi + 1e-9)
    np.testing.assert_allclose(out.a_sigma, estimate)


def test_a_vehicle_resting_on_the_floor_is_not_carried_forward():
    """On the floor the vehicle does not move under the command: no delay compensation."""
    ctrl = make()
    resting = np.r_[0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 1.0]
    state = ctrl.initial_state()
    state = type(state)(None, None, np.r_[0.6, 6.0, 0.0, 0.0])  # full thrust, rolling
    _, out = ctrl.step(state, resting, [], 0.02, reference_to(ctrl, HOVER[POS]), measured_t_s=0.0)
    np.testing.assert_allclose(out.plan.states[0], resting, atol=1e-4)  # (QP regularisation)
    flying = resting + np.r_[0, 0, 0.5, np.zeros(7)]
    _, out = ctrl.step(state, flying, [], 0.02, reference_to(ctrl, HOVER[POS]), measured_t_s=0.0)
    assert out.plan.states[0, 6] > 0.05  # in the air it is: rolled by the command
