"""The L1 adaptive module: its estimate converges to an unknown constant acceleration with the
right sign, and its filter behaves as paper eq. 6 says."""

import numpy as np

from groundstation.control.l1 import L1Adaptation
from groundstation.control.settings import L1Settings

MASS, G, T = 0.034, 9.81, 0.0025
UP = np.array([0.0, 0.0, 1.0])


def simulate(disturbance, steps=800, settings=None, known=None, period=T):
    """Point mass at hover thrust with an unknown constant acceleration; returns the state."""
    l1 = L1Adaptation(settings or L1Settings(), MASS, G)
    known = np.zeros(3) if known is None else known
    state = l1.initial()
    v = np.zeros(3)
    thrust = MASS * G
    for k in range(steps):
        state = l1.with_model(l1.update(state, k * period, v, UP, thrust), known)
        v = v + period * (disturbance + known + UP * thrust / MASS - np.array([0, 0, G]))
    return state


def test_estimate_converges_to_the_disturbance_with_its_own_sign():
    d = np.array([0.3, -0.2, -1.5])
    state = simulate(d)
    # The piecewise-constant law of eq. 5 cancels the prediction error one step late, so in
    # steady state it recovers e^{AT} d: a 1.2 % shortfall at A = -5, T = 2.5 ms.
    lag = np.exp(np.asarray(L1Settings().a_diag) * T)
    np.testing.assert_allclose(state.sigma_hat, lag * d, rtol=1e-6)
    # the model-side term is the filtered disturbance, U_sigma is its negative
    np.testing.assert_allclose(state.disturbance_estimate, lag * d, rtol=1e-3)
    np.testing.assert_allclose(state.u_sigma, -lag * d, rtol=1e-3)


def test_measurement_period_sets_the_law():
    """At the motion-capture period (120 Hz) the law holds with T = 1/120 s."""
    d = np.array([0.0, 0.0, 1.0])
    state = simulate(d, steps=400, period=1 / 120)
    lag = np.exp(np.asarray(L1Settings().a_diag) / 120)
    np.testing.assert_allclose(state.sigma_hat, lag * d, rtol=1e-6)


def test_filter_is_a_first_order_low_pass_at_the_cutoff():
    d = np.array([0.0, 0.0, 1.0])
    cutoff = 10.0
    tau_steps = int(round(1.0 / cutoff / T))
    state = simulate(d, steps=tau_steps + 2, settings=L1Settings(cutoff_rad_s=cutoff))
    # after one time constant the filtered estimate is about 1 - 1/e of the step
    assert 0.55 < state.disturbance_estimate[2] < 0.7


def test_model_term_cancels_what_it_predicts():
    """With the modelled acceleration equal to the truth, the estimate stays at zero."""
    state = simulate(np.zeros(3), steps=200, known=np.array([0.0, 0.0, -2.0]))
    np.testing.assert_allclose(state.disturbance_estimate, 0.0, atol=1e-9)


def test_estimate_is_bounded():
    state = simulate(np.array([0.0, 0.0, -50.0]), steps=400)
    assert np.all(np.abs(state.u_sigma) <= L1Settings().max_accel_m_s2 + 1e-12)


def test_a_long_gap_restarts_the_predictor_and_keeps_the_estimate():
    l1 = L1Adaptation(L1Settings(), MASS, G, max_period_s=0.05)
    state = simulate(np.array([0.0, 0.0, 1.0]))
    before = state.disturbance_estimate.copy()
    after = l1.update(state, state.t_s + 0.5, np.array([0.0, 0.0, 3.0]), UP, MASS * G)
    np.testing.assert_allclose(after.z_hat, [0.0, 0.0, 3.0])
    np.testing.assert_allclose(after.disturbance_estimate, before)
