"""Separation constraints in the OCP: the plan keeps out of the ellipsoid around a neighbour
that sits on its reference, the clamped KKT solve agrees with the general QP solver, and an
absent neighbour or radii of zero leave the problem as it was."""

import numpy as np
import pytest

from groundstation.control.controller import VehicleController
from groundstation.control.settings import ControllerSettings, SeparationSettings
from models.state import POS

MASS = 0.034
SEP = SeparationSettings(xy_m=0.15, z_m=0.25)
START = np.r_[0.0, -0.4, 1.0, 0, 0, 0, 0, 0, 0, 1.0]
NEIGHBOUR = np.r_[0.0, 0.0, 1.0, 0, 0, 0, 0, 0, 0, 1.0]  # hovering at the target


def make(separation, mode="converge", **kw):
    settings = ControllerSettings(
        variant="mpc", mode=mode, horizon_steps=10, step_s=0.1, max_neighbours=1,
        separation=separation, max_iterations=30, **kw,
    )  # fmt: skip
    return VehicleController("cf", settings, MASS, 1.0, compile_code=False)


def plan_to(ctrl, target, neighbours):
    ref = np.tile(np.r_[target, 0, 0, 0], (ctrl.settings.horizon_steps + 1, 1))
    _, out = ctrl.step(ctrl.initial_state(), START, neighbours, 0.0, ref)
    return out


def ellipsoid(points, centre, sep):
    d = np.asarray(points) - centre
    return np.sqrt((d[:, 0] ** 2 + d[:, 1] ** 2) / sep.xy_m**2 + d[:, 2] ** 2 / sep.z_m**2)


@pytest.fixture(scope="module")
def controllers():
    return {"on": make(SEP), "off": make(SeparationSettings())}


def test_the_plan_stops_outside_the_ellipsoid_of_a_neighbour_on_its_reference(controllers):
    target = NEIGHBOUR[POS]
    on = plan_to(controllers["on"], target, [NEIGHBOUR])
    off = plan_to(controllers["off"], target, [NEIGHBOUR])
    assert on.status == off.status == "ok"
    inside_off = ellipsoid(off.plan.states[1:, :3], target, SEP)
    inside_on = ellipsoid(on.plan.states[1:, :3], target, SEP)
    assert inside_off.min() < 0.5  # the control: the plain plan flies into it
    assert inside_on.min() > 0.99  # kept out, to the slack's last percent


def test_the_clamped_kkt_solution_is_the_general_qp_solvers(controllers):
    ctrl = controllers["on"]
    out = plan_to(ctrl, NEIGHBOUR[POS], [NEIGHBOUR])
    assert out.qp_path in ("kkt", "resolve", "hpipm")
    sol, success = ctrl.mpc.general_qp()  # the last QP again, through qrqp
    assert success
    w_qp = ctrl.mpc.io.arrays["w_bar"] + np.asarray(sol["x"]).ravel()
    n = ctrl.builder.separation.base
    assert np.max(np.abs(w_qp[:n] - out.plan.w[:n])) < 1e-4


def test_an_absent_neighbour_leaves_the_plan_as_without_separation(controllers):
    target = np.r_[0.0, 0.0, 1.0]
    on = plan_to(controllers["on"], target, [])
    off = plan_to(controllers["off"], target, [])
    assert np.allclose(on.plan.states, off.plan.states, atol=1e-5)
    assert np.allclose(on.plan.inputs, off.plan.inputs, atol=1e-5)


@pytest.mark.parametrize(
    "neighbour",
    [
        START.copy(),  # on top of the vehicle: the ellipsoid's centre, no direction out of it
        np.r_[0.0, -0.35, 1.05, 0, 0, 0, 0, 0, 0, 1.0],  # inside, not reachable in one step
        np.r_[0.0, -0.2, 1.0, 0, -3.0, 0, 0, 0, 0, 1.0],  # coming at it fast
        np.r_[np.nan, 0.0, 1.0, 0, 0, 0, 0, 0, 0, 1.0],  # unknown
    ],
    ids=["coincident", "inside", "head_on", "unknown"],
)
@pytest.mark.parametrize("mode", ["rti", "converge"])
def test_a_neighbour_inside_the_ellipsoid_never_breaks_the_solve(neighbour, mode):
    """The slacks keep the QP feasible wherever the neighbour is: finite inputs within their
    bounds, a plan, no exception, and the violation paid for by the slacks."""
    ctrl = make(SEP, mode=mode)
    state = ctrl.initial_state()
    lo, hi = ctrl.builder.input_bounds()
    for k in range(5):
        state, out = ctrl.step(state, START, [neighbour], 0.005 * k, np.tile(START[:6], (11, 1)))
        assert out.status == "ok"
        assert np.all(np.isfinite(out.u))
        assert np.all(out.u >= lo - 1e-9) and np.all(out.u <= hi + 1e-9)
        assert out.plan is not None and np.all(np.isfinite(out.plan.w))
    slacks = out.plan.w[ctrl.builder.separation.slack_index()]
    assert np.all(slacks >= -1e-9)
    inside = np.isfinite(neighbour).all() and np.linalg.norm(neighbour[:3] - START[:3]) < 0.1
    if inside and mode == "converge":  # from rest, the first 0.1 s cannot leave it: slacks pay
        assert slacks[0] > 0.0


def test_each_row_is_the_tangent_half_space_at_its_stage():
    """The assembled rows against the formula, row by row: n = D e at the stage's position
    columns and 1 at the row's slack, rhs = 1 + n'q - n'p_bar - s_bar (separation.py)."""
    import casadi as ca

    from groundstation.control.separation import SeparationRows
    from models.state import NU, NX

    sep = SeparationSettings(xy_m=0.15, z_m=0.25, neighbours=2)
    rows = SeparationRows(4, 2, sep, 0.1)
    rng = np.random.default_rng(3)
    w_bar = rng.normal(size=rows.base + rows.n_vars)
    pos, vel = rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    present = np.array([[1.0, 0.0]])
    matrix, rhs, lo, hi = rows.terms(ca.DM(w_bar), ca.DM(pos), ca.DM(vel), ca.DM(present))
    a, b = np.array(ca.evalf(ca.densify(matrix))), np.array(ca.evalf(rhs)).ravel()
    scale = np.r_[1 / sep.xy_m, 1 / sep.xy_m, 1 / sep.z_m]
    for k in range(1, 5):
        col = k * (NX + NU)
        for m in range(2):
            r = (k - 1) * 2 + m
            q = pos[:, m] + 0.1 * k * vel[:, m]
            u = scale * (w_bar[col : col + 3] - q)
            n = present[0, m] * scale * u / np.sqrt(u @ u + 1e-6)
            expect = np.zeros(rows.base + rows.n_vars)
            expect[col : col + 3], expect[rows.base + r] = n, 1.0
            assert np.allclose(a[r], expect, atol=1e-12)
            rhs_r = (1 + n @ q if m == 0 else -500.0) - n @ w_bar[col : col + 3]
            assert np.isclose(b[r], rhs_r - w_bar[rows.base + r], atol=1e-12)
    assert np.allclose(np.array(ca.evalf(lo)).ravel(), -w_bar[rows.base :])
