"""The L1 adaptive module of paper eqs. 4-6, on the velocity (z = v, world frame).

    predictor   z_hat_dot = -g e_z + a_model + B u_thrust + sigma_hat + A (z_hat - z)
    adaptation  sigma_hat = (e^{AT} - I)^{-1} A e^{AT} (z - z_hat)         (piecewise constant)
    filter      U_sigma   = (U_sigma_prev + sigma_hat) e^{-alpha T} - sigma_hat

with B = R(q) e_3 / m, a_model the interaction acceleration the MPC's own model predicts (DW,
KNODE-DW or none) and u_thrust the thrust over the period. Eq. 4 uses the commanded thrust;
with ``thrust_lag_s`` > 0 the command first passes through a first-order lag of that time
constant (the rotors' response plus the command and mocap latency), so that the lag of the
real thrust is not read as a disturbance (0 is the paper's form).

The module runs once per velocity measurement. T is the time between measurements: the
controller ticks faster than motion capture delivers (400 Hz against 120 Hz), and adapting on
a held measurement would read the predictor's own drift as a disturbance.

Sign convention (FACTS.md section 4): sigma_hat estimates the unmodelled acceleration with its
own sign, and U_sigma -> -LPF(sigma_hat) is the classical L1 *control* term. The MPC model must
predict the disturbance, not cancel it, so the term added to the model is
``disturbance_estimate = -U_sigma = LPF(sigma_hat)``; adding U_sigma itself, as eq. 7 prints,
would make the MPC double a constant disturbance instead of rejecting it
(tests/unit/test_l1.py and the closed-loop test settle this).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from groundstation.control.settings import L1Settings

_ZERO = np.zeros(3)
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class L1State:
    """Predictor, filter and the last measurement; vectors in the world frame (SI)."""

    z_hat: np.ndarray = field(default_factory=lambda: _ZERO)  # predicted velocity [m/s]
    sigma_hat: np.ndarray = field(default_factory=lambda: _ZERO)  # raw estimate [m/s^2]
    u_sigma: np.ndarray = field(default_factory=lambda: _ZERO)  # filtered U_sigma [m/s^2]
    t_s: float = -np.inf  # time of the last measurement [s]
    z: np.ndarray = field(default_factory=lambda: _ZERO)  # last measured velocity [m/s]
    body_z: np.ndarray = field(default_factory=lambda: _UP)  # body z axis at t_s (world)
    a_model: np.ndarray = field(default_factory=lambda: _ZERO)  # model accel at t_s [m/s^2]
    thrust_n: float = np.nan  # the thrust the predictor believes the rotors give [N]

    @property
    def started(self) -> bool:
        return bool(np.isfinite(self.t_s))

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The term the MPC model adds to v_dot [m/s^2]: -U_sigma."""
        return -self.u_sigma


class L1Adaptation:
    """Pure L1 module: ``update(state, measurement...) -> state``."""

    def __init__(
        self, settings: L1Settings, mass_kg: float, gravity_m_s2: float, max_period_s: float = 0.1
    ) -> None:
        self.settings = settings
        self.mass = mass_kg
        self.gravity = np.array([0.0, 0.0, gravity_m_s2])
        self.a = np.asarray(settings.a_diag, dtype=float)
        self.max_period = max_period_s

    def initial(self) -> L1State:
        return L1State()

    def adaptation_gain(self, period_s: float) -> np.ndarray:
        """(e^{AT} - I)^{-1} A e^{AT} for diagonal A, period T [s]."""
        e_at = np.exp(self.a * period_s)
        return self.a * e_at / (e_at - 1.0)

    def update(
        self, state: L1State, t_s: float, velocity: np.ndarray, body_z: np.ndarray, thrust_n: float
    ) -> L1State:
        """A new velocity measurement at t_s [s]: integrate the predictor over the time since
        the previous one with the thrust held over it [N], then adapt and filter.

        A gap longer than ``max_period_s`` restarts the predictor at the measurement and keeps
        the filtered estimate."""
        z = np.asarray(velocity, dtype=float)
        body_z = np.asarray(body_z, dtype=float)
        period = t_s - state.t_s
        if not state.started or not 0.0 < period <= self.max_period:
            return replace(
                state, z_hat=z, sigma_hat=_ZERO, t_s=t_s, z=z, body_z=body_z, thrust_n=thrust_n
            )
        thrust = self._rotor_thrust(state.thrust_n, thrust_n, period)
        z_hat_dot = (
            -self.gravity
            + state.a_model
            + state.body_z * (thrust / self.mass)
            + state.sigma_hat
            + self.a * (state.z_hat - state.z)
        )
        z_hat = state.z_hat + period * z_hat_dot
        sigma = self.adaptation_gain(period) * (z - z_hat)
        decay = np.exp(-self.settings.cutoff_rad_s * period)
        bound = self.settings.max_accel_m_s2
        u_sigma = np.clip((state.u_sigma + sigma) * decay - sigma, -bound, bound)
        return L1State(z_hat, sigma, u_sigma, t_s, z, body_z, state.a_model, thrust)

    def _rotor_thrust(self, believed: float, commanded: float, period: float) -> float:
        """The thrust over the period: the command through the actuator lag (if any)."""
        tau = self.settings.thrust_lag_s
        if tau <= 0.0 or not np.isfinite(believed):
            return commanded
        return believed + (1.0 - np.exp(-period / tau)) * (commanded - believed)

    def with_model(self, state: L1State, a_model: np.ndarray) -> L1State:
        """Record the model's interaction acceleration at the last measurement [m/s^2]."""
        return replace(state, a_model=np.asarray(a_model, dtype=float))
