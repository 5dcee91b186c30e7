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

Sign convention: sigma_hat estimates the unmodelled acceleration with its own sign, and
U_sigma -> -LPF(sigma_hat) is the classical L1 *control* term (paper eqs. 4-6; Hovakimyan and
Cao, L1 Adaptive Control Theory, SIAM 2010). The MPC model must predict the disturbance, not
cancel it, so the term added to the model is ``disturbance_estimate = -U_sigma =
LPF(sigma_hat)``; adding U_sigma itself, as eq. 7 prints, would make the MPC double a constant
disturbance instead of rejecting it (tests/unit/test_l1.py and the closed-loop test settle
this).

The law is written once, in casadi (:meth:`L1Adaptation.update_expr`): the controller's
per-tick compiled function embeds it, and :meth:`L1Adaptation.update` evaluates the same
expression for offline use and tests. Its state travels as :class:`L1State`, whose flat form
(:meth:`L1State.as_vector`, layout ``L1_FIELDS``) is what the compiled function reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import casadi as ca
import numpy as np

from groundstation.control.settings import L1Settings

_ZERO = np.zeros(3)
_UP = np.array([0.0, 0.0, 1.0])
_NEVER = -1e30  # t_s of a state that never saw a measurement, in the flat form [s]
_AT_BOUND = 1e-6  # a command this close to a bound is at it [N, rad/s]

# Flat layout of L1State: field name -> slice of the vector.
L1_FIELDS = {
    "z_hat": slice(0, 3),
    "sigma_hat": slice(3, 6),
    "u_sigma": slice(6, 9),
    "t_s": slice(9, 10),
    "z": slice(10, 13),
    "body_z": slice(13, 16),
    "a_model": slice(16, 19),
    "thrust_n": slice(19, 20),
}
L1_SIZE = 20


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
    _vector: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def started(self) -> bool:
        return bool(np.isfinite(self.t_s))

    @property
    def disturbance_estimate(self) -> np.ndarray:
        """The term the MPC model adds to v_dot [m/s^2]: -U_sigma."""
        return -self.u_sigma

    def as_vector(self) -> np.ndarray:
        """The flat form (L1_FIELDS); computed once per state. Do not modify it."""
        if self._vector is None:
            vec = np.empty(L1_SIZE)
            for f in fields(self):
                if f.name in L1_FIELDS:
                    vec[L1_FIELDS[f.name]] = getattr(self, f.name)
            vec[9] = vec[9] if np.isfinite(vec[9]) else _NEVER
            vec[19] = vec[19] if np.isfinite(vec[19]) else 0.0  # only read once started
            object.__setattr__(self, "_vector", vec)
        return self._vector

    @classmethod
    def from_vector(cls, vec: np.ndarray) -> L1State:
        """The state of a flat vector (owned by the new state from now on)."""
        t_s = float(vec[9]) if vec[9] > 0.5 * _NEVER else -np.inf
        state = cls(
            vec[0:3], vec[3:6], vec[6:9], t_s, vec[10:13], vec[13:16], vec[16:19], float(vec[19])
        )
        object.__setattr__(state, "_vector", vec)
        return state


class L1Adaptation:
    """Pure L1 module: ``update(state, measurement...) -> state``.

    ``input_bounds`` (lo, hi) are the controller's input bounds [N, rad/s] (thrust, body
    rates): the command the predictor uses is clipped to them, a command at one of them
    freezes the adaptation, and they set the projection of the estimate (module docstring
    of the anti-windup below). Without them (offline use) the thrust is unbounded.
    ``floor_z_m``: below it [m, world z] the vehicle is on the floor (the controller passes
    its floor height plus margin; default: no floor)."""

    def __init__(
        self,
        settings: L1Settings,
        mass_kg: float,
        gravity_m_s2: float,
        max_period_s: float = 0.1,
        input_bounds: tuple[np.ndarray, np.ndarray] | None = None,
        floor_z_m: float = -np.inf,
    ) -> None:
        self.settings = settings
        self.mass = mass_kg
        self.gravity = np.array([0.0, 0.0, gravity_m_s2])
        self.a = np.asarray(settings.a_diag, dtype=float)
        self.max_period = max_period_s
        self.floor_z = floor_z_m
        if input_bounds is None:
            input_bounds = (np.r_[0.0, -np.full(3, np.inf)], np.full(4, np.inf))
        self.lo, self.hi = (np.asarray(b, dtype=float) for b in input_bounds)
        self._function = self.update_function()

    def initial(self) -> L1State:
        return L1State()

    def adaptation_gain(self, period_s: float) -> np.ndarray:
        """(e^{AT} - I)^{-1} A e^{AT} for diagonal A, period T [s]."""
        e_at = np.exp(self.a * period_s)
        return self.a * e_at / (e_at - 1.0)

    def update_expr(self, state, t_s, position, velocity, body_z, u_cmd):
        """The new flat state (casadi) after a measurement at t_s [s] of the position [m] and
        velocity [m/s] (world) and the body z axis, with u_cmd the command [N, rad/s] in force
        since the previous measurement.

        - **Predictor**: integrated over the time since the previous measurement with the
          thrust the rotors give: the command within the thrust bounds through the lag of
          ``thrust_lag_s``. A gap longer than ``max_period_s`` (or none yet) restarts the
          predictor at the measurement and keeps the filtered estimate.
        - **Bursts**: a measurement less than ``min_period_s`` after the previous one leaves
          the state as it is (the next one adapts over the whole gap). The adaptation gain
          grows as 1/T: frames that reach the ground together (a starved or batching mocap
          link) would otherwise turn velocity noise into an estimate at its cap.
        - **Anti-windup** ("freeze"): while u_cmd has an input at its bound or the vehicle is
          on the floor, the predictor restarts at each measurement and the estimate is held:
          a saturated mixer and the floor's reaction are forces the model does not have, and
          adapting on them winds the estimate up against its bound (docs/controllers.md).
        - **Projection**: the filtered estimate a is moved onto the accelerations the thrust
          bounds can hold, T_min <= m |g e_z - a_model - a| <= T_max (an estimate outside
          cannot be acted upon, and would put the MPC's input reference outside its bounds),
          and each component capped at ``max_accel_m_s2``.
        """
        st = self.settings
        f = {name: state[sl] for name, sl in L1_FIELDS.items()}
        period = t_s - f["t_s"]
        early = ca.logic_and(period >= 0.0, period < st.min_period_s)
        valid = ca.logic_and(period > 0.0, period <= self.max_period)
        period = ca.if_else(valid, period, self.max_period)  # finite in both branches
        command = ca.fmin(ca.fmax(u_cmd[0], self.lo[0]), self.hi[0])
        thrust = self._rotor_thrust(f["thrust_n"], command, period)
        z_hat_dot = (
            -ca.DM(self.gravity)
            + f["a_model"]
            + f["body_z"] * (thrust / self.mass)
            + f["sigma_hat"]
            + ca.DM(self.a) * (f["z_hat"] - f["z"])
        )
        z_hat = f["z_hat"] + period * z_hat_dot
        e_at = ca.exp(ca.DM(self.a) * period)
        sigma = ca.DM(self.a) * e_at / (e_at - 1.0) * (velocity - z_hat)
        decay = ca.exp(-st.cutoff_rad_s * period)
        u_sigma = self._project((f["u_sigma"] + sigma) * decay - sigma, f["a_model"])
        adapted = ca.vertcat(z_hat, sigma, u_sigma, t_s, velocity, body_z, f["a_model"], thrust)
        held = ca.vertcat(
            velocity, f["sigma_hat"], f["u_sigma"], t_s, velocity, body_z, f["a_model"], thrust
        )
        restart = ca.vertcat(
            velocity, ca.DM.zeros(3), f["u_sigma"], t_s, velocity, body_z, f["a_model"], command
        )
        if st.anti_windup == "freeze":
            adapted = ca.if_else(self.frozen(position, u_cmd), held, adapted)
        return ca.if_else(early, state, ca.if_else(valid, adapted, restart))

    def frozen(self, position, u_cmd):
        """1 when the adaptation holds: an input of u_cmd at its bound, or on the floor."""
        saturated = 0
        for i in range(4):
            if np.isfinite(self.lo[i]):
                saturated = saturated + (u_cmd[i] <= self.lo[i] + _AT_BOUND)
            if np.isfinite(self.hi[i]):
                saturated = saturated + (u_cmd[i] >= self.hi[i] - _AT_BOUND)
        return ca.logic_or(saturated > 0, position[2] <= self.floor_z)

    def _project(self, u_sigma, a_model):
        """U_sigma with its estimate -U_sigma within what the thrust holds and the cap."""
        cap = self.settings.max_accel_m_s2
        estimate = ca.fmin(ca.fmax(-u_sigma, -cap), cap)
        if np.isfinite(self.hi[0]):
            need = ca.DM(self.gravity) - a_model - estimate  # thrust / m that holds hover
            size = ca.norm_2(need)
            held = ca.fmin(ca.fmax(size, self.lo[0] / self.mass), self.hi[0] / self.mass)
            estimate = ca.DM(self.gravity) - a_model - need * (held / ca.fmax(size, 1e-9))
            estimate = ca.fmin(ca.fmax(estimate, -cap), cap)
        return -estimate

    def _rotor_thrust(self, believed, commanded, period):
        """The thrust over the period: the command through the actuator lag (if any)."""
        tau = self.settings.thrust_lag_s
        if tau <= 0.0:
            return commanded
        return believed + (1.0 - ca.exp(-period / tau)) * (commanded - believed)

    def update_function(self) -> ca.Function:
        """(flat state, t, position, velocity, body_z, u) -> flat state (SX)."""
        vec, t = ca.SX.sym("l1", L1_SIZE), ca.SX.sym("t")
        p, v, bz = ca.SX.sym("p", 3), ca.SX.sym("v", 3), ca.SX.sym("body_z", 3)
        u = ca.SX.sym("u", 4)
        new = self.update_expr(vec, t, p, v, bz, u)
        return ca.Function("l1_update", [vec, t, p, v, bz, u], [new])

    def update(
        self,
        state: L1State,
        t_s: float,
        velocity: np.ndarray,
        body_z: np.ndarray,
        thrust_n: float,
        position: np.ndarray | None = None,
        rates: np.ndarray | None = None,
    ) -> L1State:
        """:meth:`update_expr` on numbers (offline and tests; the controller runs it compiled).
        ``position`` defaults to far above the floor, ``rates`` to zero."""
        p = np.r_[0.0, 0.0, 1e6] if position is None else position
        u = np.r_[thrust_n, np.zeros(3) if rates is None else rates]
        new = self._function(state.as_vector(), t_s, p, velocity, body_z, u)
        return L1State.from_vector(np.asarray(new, dtype=float).ravel())

    def with_model(self, state: L1State, a_model: np.ndarray) -> L1State:
        """Record the model's interaction acceleration at the last measurement [m/s^2]."""
        return replace(state, a_model=np.asarray(a_model, dtype=float))
