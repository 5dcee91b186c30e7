"""The L1 adaptive module of paper eqs. 4-6, on the velocity (z = v, world frame).

    predictor   z_hat_dot = -g e_z + a_model + B u_thrust + sigma_hat + A (z_hat - z)
    adaptation  sigma_hat = (e^{AT} - I)^{-1} A e^{AT} (z - z_hat)         (piecewise constant)
    filter      U_sigma   = (U_sigma_prev + sigma_hat) e^{-alpha T} - sigma_hat

with B = R(q) e_3 / m, a_model the interaction acceleration the MPC's own model predicts (DW,
KNODE-DW or none) and u_thrust the thrust commanded at the previous step.

Sign convention (FACTS.md section 4): sigma_hat estimates the unmodelled acceleration with its
own sign, and U_sigma -> -LPF(sigma_hat) is the classical L1 *control* term. The MPC model must
predict the disturbance, not cancel it, so the term added to the model is
``disturbance_estimate = -U_sigma = LPF(sigma_hat)``; adding U_sigma itself, as eq. 7 prints,
would make the MPC double a constant disturbance instead of rejecting it
(tests/unit/test_l1.py and the closed-loop test settle this).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from groundstation.control.settings import L1Settings


@dataclass(frozen=True)
class L1State:
    """Predictor and filter state; vectors are world-frame accelerations/velocities (SI)."""

    z_hat: np.ndarray  # predicted velocity [m/s]
    sigma_hat: np.ndarray  # raw disturbance estimate [m/s^2]
    u_sigma: np.ndarray  # filtered control term U_sigma [m/s^2]
    started: bool = False

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The term the MPC model adds to v_dot [m/s^2]: -U_sigma."""
        return -self.u_sigma


class L1Adaptation:
    """Pure L1 module: ``step(state, ...) -> state`` at a fixed period."""

    def __init__(
        self, settings: L1Settings, mass_kg: float, gravity_m_s2: float, period_s: float
    ) -> None:
        if period_s <= 0.0:
            raise ValueError("the L1 period must be positive")
        self.settings = settings
        self.mass = mass_kg
        self.gravity = np.array([0.0, 0.0, gravity_m_s2])
        self.period = period_s
        a = np.asarray(settings.a_diag, dtype=float)
        e_at = np.exp(a * period_s)
        self.a = a
        self.adapt_gain = a * e_at / (e_at - 1.0)  # (e^{AT} - I)^{-1} A e^{AT}, diagonal
        self.decay = np.exp(-settings.cutoff_rad_s * period_s)

    def initial(self) -> L1State:
        zero = np.zeros(3)
        return L1State(zero, zero, zero, started=False)

    def adapt(self, state: L1State, velocity: np.ndarray) -> L1State:
        """Adaptation law and filter (eqs. 5, 6) at a sample: the estimate for this period."""
        z = np.asarray(velocity, dtype=float)
        z_hat = state.z_hat if state.started else z
        sigma = self.adapt_gain * (z - z_hat)
        u_sigma = (state.u_sigma + sigma) * self.decay - sigma
        bound = self.settings.max_accel_m_s2
        return L1State(z_hat, sigma, np.clip(u_sigma, -bound, bound), started=True)

    def predict(
        self,
        state: L1State,
        velocity: np.ndarray,
        body_z: np.ndarray,
        thrust_n: float,
        a_model: np.ndarray,
    ) -> L1State:
        """Advance the predictor (eq. 4) over one period with the thrust command held over it
        [N], the body z axis (world), and the model's interaction acceleration [m/s^2]."""
        z = np.asarray(velocity, dtype=float)
        z_hat_dot = (
            -self.gravity
            + a_model
            + body_z * (thrust_n / self.mass)
            + state.sigma_hat
            + self.a * (state.z_hat - z)
        )
        return L1State(
            state.z_hat + self.period * z_hat_dot, state.sigma_hat, state.u_sigma, started=True
        )

    def step(
        self,
        state: L1State,
        velocity: np.ndarray,
        body_z: np.ndarray,
        thrust_n: float,
        a_model: np.ndarray,
    ) -> L1State:
        """``adapt`` then ``predict``: one full period."""
        adapted = self.adapt(state, velocity)
        return self.predict(adapted, velocity, body_z, thrust_n, a_model)
