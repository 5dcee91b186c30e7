"""The L1 adaptive module: its estimate converges to an unknown constant acceleration with the
right sign, and its filter behaves as paper eq. 6 says."""

import numpy as np

from groundstation.control.l1 import L1Adaptation
from groundstation.control.settings import L1Settings

MASS, G, T = 0.034, 9.81, 1.0 / 120.0  # T: the motion-capture period [s]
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
    # steady state it recovers e^{AT} d: a 4 % shortfall at A = -5, T = 1/120 s.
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


BOUNDS = (np.array([0.0, -6.0, -6.0, -3.0]), np.array([0.62, 6.0, 6.0, 3.0]))


def adapted_state(l1, disturbance, steps=400):
    """The state after hovering ``steps`` periods under a constant unknown acceleration."""
    state, v, thrust = l1.initial(), np.zeros(3), MASS * G
    for k in range(steps):
        state = l1.update(state, k * T, v, UP, thrust, position=np.r_[0.0, 0.0, 1.0])
        v = v + T * (disturbance + UP * thrust / MASS - np.array([0, 0, G]))
    return state


def test_a_command_at_its_bound_holds_the_estimate():
    l1 = L1Adaptation(L1Settings(), MASS, G, input_bounds=BOUNDS, floor_z_m=0.03)
    state = adapted_state(l1, np.array([0.0, 0.0, -2.0]))
    t, z = state.t_s + T, np.array([0.0, 0.0, -0.5])  # a velocity the predictor does not expect
    for u in (np.r_[0.0, 0.0, 6.0], np.zeros(3)):  # a rate at its bound, the thrust at its bound
        thrust = 0.62 if not u.any() else MASS * G
        held = l1.update(state, t, z, UP, thrust, position=np.r_[0, 0, 1.0], rates=u)
        np.testing.assert_allclose(held.disturbance_estimate, state.disturbance_estimate)
        np.testing.assert_allclose(held.z_hat, z)  # the predictor restarts at the measurement
    free = l1.update(state, t, z, UP, MASS * G, position=np.r_[0, 0, 1.0])
    assert not np.allclose(free.sigma_hat, state.sigma_hat)  # and adapts once free again


def test_on_the_floor_the_estimate_is_held():
    """At rest on the floor with the thrust below the weight plus the force, the velocity stays
    zero: the plain law reads the floor's reaction as an upward disturbance."""
    settings = L1Settings()
    l1 = L1Adaptation(settings, MASS, G, input_bounds=BOUNDS, floor_z_m=0.03)
    plain = L1Adaptation(L1Settings(anti_windup="none"), MASS, G, input_bounds=BOUNDS)
    floor = np.zeros(3)
    held, wound = l1.initial(), plain.initial()
    for k in range(200):
        held = l1.update(held, k * T, np.zeros(3), UP, 0.5, position=floor)
        wound = plain.update(wound, k * T, np.zeros(3), UP, 0.5, position=floor)
    np.testing.assert_allclose(held.disturbance_estimate, 0.0)
    assert wound.disturbance_estimate[2] < -3.0  # 0.5 N would climb: the floor holds it


def test_the_estimate_stays_within_what_the_thrust_can_hold():
    l1 = L1Adaptation(L1Settings(anti_windup="none"), MASS, G, input_bounds=BOUNDS)
    for d in (np.array([0.0, 0.0, -20.0]), np.array([15.0, 0.0, -5.0])):
        est = adapted_state(l1, d).disturbance_estimate
        need = MASS * np.linalg.norm(np.array([0.0, 0.0, G]) - est)
        assert need <= BOUNDS[1][0] + 1e-9
        assert np.all(np.abs(est) <= L1Settings().max_accel_m_s2 + 1e-12)
    # a disturbance the thrust holds is estimated as before (the projection is inactive)
    d = np.array([0.3, -0.2, -1.5])
    lag = np.exp(np.asarray(L1Settings().a_diag) * T)
    np.testing.assert_allclose(adapted_state(l1, d).sigma_hat, lag * d, rtol=1e-6)


def test_the_predictor_sees_the_thrust_within_its_bounds():
    l1 = L1Adaptation(L1Settings(anti_windup="none"), MASS, G, input_bounds=BOUNDS)
    state = adapted_state(l1, np.zeros(3), steps=50)
    t, v = state.t_s + T, state.z
    at_bound = l1.update(state, t, v, UP, 0.62)
    above = l1.update(state, t, v, UP, 5.0)  # a command the rotors cannot give
    np.testing.assert_allclose(above.as_vector(), at_bound.as_vector())


def _worst_estimate(times, settings):
    """Largest |estimate| component [m/s^2] at hover with velocity noise (std 3 cm/s)."""
    bounds = (np.r_[0.0, -6.0, -6.0, -6.0], np.r_[0.62, 6.0, 6.0, 6.0])
    l1 = L1Adaptation(settings, MASS, G, 0.1, bounds)
    state, rng, worst = l1.initial(), np.random.default_rng(0), 0.0
    for t in times:
        v = rng.normal(0.0, 0.03, 3)
        state = l1.update(state, t, v, UP, MASS * G, position=np.r_[0.0, 0.0, 1.0])
        worst = max(worst, float(np.abs(state.disturbance_estimate).max()))
    return worst


def test_frames_arriving_in_a_burst_do_not_wind_the_estimate_up():
    """Every tenth 120 Hz frame followed by two more 0.3 and 0.6 ms later (what a starved
    mocap process publishes): those are skipped, and the estimate stays as small as on the
    regular stream; adapting on them (min_period_s = 0) puts it at its cap."""
    regular = np.arange(0.0, 3.0, T)
    burst = np.sort(np.concatenate([regular, regular[::10] + 3e-4, regular[::10] + 6e-4]))
    calm = _worst_estimate(regular, L1Settings())
    assert calm < 1.0
    assert _worst_estimate(burst, L1Settings()) < 1.2 * calm
    cap = L1Settings().max_accel_m_s2
    assert _worst_estimate(burst, L1Settings(min_period_s=0.0)) > 0.9 * cap
