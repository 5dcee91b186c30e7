"""The numpy and casadi forms of each model agree on random inputs."""

import casadi as ca
import numpy as np
import pytest

from models import params
from models.downwash import pair_force_ca, pair_force_np, team_wrench_np
from models.nominal import f_nom_ca, f_nom_np
from models.rotation import quat_from_rotvec_np, rotation_ca, rotation_np

RNG = np.random.default_rng(7)


def random_quats(n):
    return quat_from_rotvec_np(RNG.normal(scale=0.4, size=(n, 3)))


def test_rotation_forms_agree_and_are_orthonormal():
    x = ca.SX.sym("q", 4)
    f = ca.Function("R", [x], [rotation_ca(x)])
    for q in random_quats(20):
        r = rotation_np(q)
        np.testing.assert_allclose(np.array(f(q)), r, atol=1e-12)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)


def test_nominal_forms_agree_on_random_states():
    vp, env = params.crazyflie(), params.environment()
    x, u, a = ca.SX.sym("x", 10), ca.SX.sym("u", 4), ca.SX.sym("a", 3)
    f = ca.Function("f", [x, u, a], [f_nom_ca(x, u, vp.mass_kg, env.gravity_m_s2, a)])
    n = 50
    xs = np.concatenate([RNG.normal(size=(n, 6)), random_quats(n)], axis=1)
    us = np.concatenate([RNG.uniform(0, 0.7, size=(n, 1)), RNG.normal(size=(n, 3))], axis=1)
    acc = RNG.normal(size=(n, 3))
    batch = f_nom_np(xs, us, vp.mass_kg, env.gravity_m_s2, acc)
    for i in range(n):
        np.testing.assert_allclose(
            np.array(f(xs[i], us[i], acc[i])).ravel(), batch[i], rtol=1e-12, atol=1e-12
        )


def test_hover_is_an_equilibrium():
    vp, env = params.crazyflie(), params.environment()
    x = np.r_[np.zeros(6), 0, 0, 0, 1.0]
    u = np.r_[vp.mass_kg * env.gravity_m_s2, 0, 0, 0]
    np.testing.assert_allclose(f_nom_np(x, u, vp.mass_kg, env.gravity_m_s2), 0, atol=1e-15)


@pytest.mark.parametrize("which", ["truth", "controller"])
def test_downwash_forms_agree_on_random_pairs(which):
    p = params.downwash(which)
    pl, vl, pt, qt = (ca.SX.sym(n, k) for n, k in (("pl", 3), ("vl", 3), ("pt", 3), ("qt", 4)))
    f = ca.Function("dw", [pl, vl, pt, qt], [pair_force_ca(pl, vl, pt, qt, p)])
    n = 200
    p_top = RNG.normal(scale=0.2, size=(n, 3))
    p_low = p_top + np.c_[RNG.normal(scale=0.1, size=(n, 2)), -RNG.uniform(-0.2, 1.1, n)]
    v_low = RNG.normal(scale=0.5, size=(n, 3))
    q_top = random_quats(n)
    batch = pair_force_np(p_low, v_low, p_top, rotation_np(q_top), p)
    assert np.count_nonzero(np.abs(batch[:, 2]) > 1e-3) > n // 3
    for i in range(n):
        got = np.array(f(p_low[i], v_low[i], p_top[i], q_top[i])).ravel()
        np.testing.assert_allclose(got, batch[i], rtol=1e-10, atol=1e-13)


def test_downwash_gradient_is_finite_on_the_stack_axis():
    p = params.downwash("controller")
    pl = ca.SX.sym("pl", 3)
    force = pair_force_ca(pl, ca.DM.zeros(3), ca.DM.zeros(3), ca.DM([0, 0, 0, 1]), p)
    jac = ca.Function("J", [pl], [ca.jacobian(force, pl)])
    for offset in ([0, 0, -0.2], [1e-9, 0, -0.3], [0, 0, -1e-3], [0, 0, 0.05]):
        assert np.all(np.isfinite(np.array(jac(offset))))


def test_team_sum_matches_pairwise_sum():
    p = params.downwash("truth")
    pos = np.array([[0, 0, 1.4], [0.05, 0, 1.2], [0, 0.02, 0.9]])
    vel = RNG.normal(scale=0.1, size=(3, 3))
    rot = rotation_np(quat_from_rotvec_np(RNG.normal(scale=0.05, size=(3, 3))))
    forces, _ = team_wrench_np(pos, vel, rot, p)
    expect = pair_force_np(pos[2], vel[2], pos[0], rot[0], p) + pair_force_np(
        pos[2], vel[2], pos[1], rot[1], p
    )
    np.testing.assert_allclose(forces[2], expect, rtol=1e-12)
    assert np.linalg.norm(forces[0]) < 1e-12  # nobody above the top vehicle
