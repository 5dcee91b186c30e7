"""The optimal control problem of paper eq. 3 and its Gauss-Newton QP, built in casadi.

Decision variables w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N] (the order hpipm
requires), then, with separation constraints (``[formation.mpc_separation]``), one slack per
stage and neighbour (groundstation/control/separation.py). Stage cost
||x_j - x_ref_j||_Q^2 + ||u_j - u_ref||_R^2, terminal
||x_N - x_ref_N||_P^2 with P = terminal_scale * Q. The input is penalised against its
reference (hover thrust corrected for the modelled disturbance, zero rates) rather than against
zero, as practical implementations do. Dynamics x_{j+1} = RK4(model, x_j, u_j, step_s), with
the interaction acceleration held over each step at its value at the step's start (one
downwash evaluation per stage instead of four).

Runtime parameters (:class:`ParamLayout`, never a rebuild): the position/velocity reference
of every stage, the yaw reference, the input reference, the L1 estimate, and each neighbour's
position, velocity, attitude and presence; neighbours are propagated at constant velocity
over the horizon inside the model (KNODE-DW paper section III-B).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from groundstation.control.model import NeighbourSymbols, PredictionModel
from groundstation.control.separation import SeparationRows
from groundstation.control.settings import ControllerSettings
from models.integrators import rk4
from models.state import NU, NX

# Offsets inside one neighbour's parameter block.
NB_POS, NB_VEL, NB_QUAT, NB_PRESENT = slice(0, 3), slice(3, 6), slice(6, 10), 10


@dataclass(frozen=True)
class ParamLayout:
    """Where each runtime parameter sits in the flat parameter vector."""

    n_stages: int
    max_neighbours: int
    neighbour_size: int = 11  # position 3, velocity 3, quaternion 4, presence 1

    @property
    def ref(self) -> slice:
        """Reference [p(3), v(3)] of stages 0..N, stage-major."""
        return slice(0, 6 * (self.n_stages + 1))

    @property
    def yaw(self) -> int:
        return self.ref.stop

    @property
    def a_sigma(self) -> slice:
        return slice(self.yaw + 1, self.yaw + 4)

    def neighbour(self, m: int) -> slice:
        start = self.a_sigma.stop + self.neighbour_size * m
        return slice(start, start + self.neighbour_size)

    @property
    def size(self) -> int:
        return self.a_sigma.stop + self.neighbour_size * self.max_neighbours

    def pack(
        self,
        ref_pv: np.ndarray,
        yaw: float,
        a_sigma: np.ndarray,
        neighbours: list[np.ndarray],
    ) -> np.ndarray:
        """Flat parameters from ref_pv (N+1, 6), and neighbour rows [p, v, q] (10 each)."""
        out = np.zeros(self.size)
        out[self.ref] = np.asarray(ref_pv, dtype=float).ravel()
        out[self.yaw] = yaw
        out[self.a_sigma] = a_sigma
        for m, row in enumerate(neighbours[: self.max_neighbours]):
            out[self.neighbour(m)] = np.r_[row, 1.0]
        return out


class OcpBuilder:
    """Builds the QP functions of one controller; pure and deterministic."""

    def __init__(self, settings: ControllerSettings, model: PredictionModel) -> None:
        self.settings = settings
        self.model = model
        self.layout = ParamLayout(settings.horizon_steps, settings.max_neighbours)
        self.separation = SeparationRows(
            settings.horizon_steps, settings.max_neighbours, settings.separation, settings.step_s
        )

    @property
    def n_stages(self) -> int:
        return self.settings.horizon_steps

    @property
    def n_w(self) -> int:
        """Plan [x_0, u_0, ..., x_N] and, with separation constraints, their slacks."""
        return self.n_stages * (NX + NU) + NX + self.separation.n_vars

    def _stage(self, x, u, p, t_ahead):
        """x_{k+1} from x_k, u_k at t_ahead = k step_s into the horizon (casadi)."""
        lay, dt = self.layout, self.settings.step_s
        neighbours = self._neighbours(p, t_ahead)
        a_ext = self.model.interaction_accel(x, neighbours) + p[lay.a_sigma]

        def f(xx, uu):
            return self.model.xdot_with(xx, uu, a_ext)

        return rk4(f, x, u, dt)

    def _neighbours(self, p, t_ahead) -> list[NeighbourSymbols]:
        out = []
        for m in range(self.layout.max_neighbours):
            nb = p[self.layout.neighbour(m)]
            position = nb[NB_POS] + t_ahead * nb[NB_VEL]
            out.append(NeighbourSymbols(position, nb[NB_QUAT], nb[NB_PRESENT]))
        return out

    def stage_function(self) -> ca.Function:
        """(x, u, p, t_ahead) -> (x_next, A, B): one stage and its Jacobians, in SX."""
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        p, t_ahead = ca.SX.sym("p", self.layout.size), ca.SX.sym("t_ahead")
        x_next = self._stage(x, u, p, t_ahead)
        return ca.Function(
            "stage", [x, u, p, t_ahead], [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, u)]
        )

    def interaction_function(self) -> ca.Function:
        """(x, p) -> modelled interaction acceleration now [m/s^2, world]."""
        x, p = ca.SX.sym("x", NX), ca.SX.sym("p", self.layout.size)
        return ca.Function(
            "interaction", [x, p], [self.model.interaction_accel(x, self._neighbours(p, 0.0))]
        )

    def u_ref(self, a_ext):
        """Input reference: the thrust that holds hover against gravity and the modelled
        accelerations a_ext (within the thrust bounds), and zero body rates."""
        s = self.settings
        g = self.model.gravity_m_s2
        need = self.model.mass_kg * ca.norm_2(ca.vertcat(0, 0, g) - a_ext)
        return ca.vertcat(ca.fmin(ca.fmax(need, s.thrust_min_n), s.thrust_max_n), 0, 0, 0)

    def x_ref(self, p, k: int):
        lay = self.layout
        ref = p[lay.ref][6 * k : 6 * k + 6]
        half = 0.5 * p[lay.yaw]
        return ca.vertcat(ref, 0, 0, ca.sin(half), ca.cos(half))

    def weights(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = self.settings.weights
        q = np.r_[w.position, w.velocity, w.attitude]
        r = np.r_[w.thrust, w.rates]
        return q, r, w.terminal_scale * q

    def hessian(self) -> ca.DM:
        q, r, p = self.weights()
        diag = np.concatenate([np.r_[q, r]] * self.n_stages + [p, self.separation.hessian_diag()])
        return ca.DM(ca.Sparsity.diag(self.n_w), 2.0 * diag)

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.settings
        lo = np.r_[s.thrust_min_n, -np.asarray(s.rate_max_rad_s)]
        hi = np.r_[s.thrust_max_n, np.asarray(s.rate_max_rad_s)]
        return lo, hi

    def _split(self, w):
        n = self.n_stages
        xs = [w[k * (NX + NU) : k * (NX + NU) + NX] for k in range(n + 1)]
        us = [w[k * (NX + NU) + NX : (k + 1) * (NX + NU)] for k in range(n)]
        return xs, us

    def input_index(self) -> np.ndarray:
        """Positions of the inputs u_0..u_{N-1} in w, stage-major (N * 4)."""
        stride = NX + NU
        return np.array([k * stride + NX + j for k in range(self.n_stages) for j in range(NU)])

    def bounded_index(self) -> np.ndarray:
        """Positions in w of the variables with box bounds: the inputs, then the slacks."""
        return np.r_[self.input_index(), self.separation.slack_index()].astype(int)

    def clamp_start(self) -> np.ndarray:
        """The clamp vector of a fresh plan (groundstation/control/kkt.py): inputs free,
        separation slacks at their lower bound 0, separation rows inactive."""
        slacks, rows = self.separation.clamp_start()
        return np.r_[np.zeros(self.n_stages * NU), slacks, rows]

    def shift(self, w_prev, phi):
        """Plan re-sampled phi steps later (0 <= phi <= 1): states interpolated, inputs held."""
        xs, us = self._split(w_prev)
        n = self.n_stages
        parts = []
        for k in range(n):
            parts += [(1 - phi) * xs[k] + phi * xs[k + 1], us[k]]
        parts.append(xs[n])
        parts.append(w_prev[self.separation.base :])
        return ca.vertcat(*parts)

    def next_state_function(self) -> ca.Function:
        """(x, u, p, t_ahead) -> x_next: one stage without its Jacobians (roll-outs)."""
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        p, t_ahead = ca.SX.sym("p", self.layout.size), ca.SX.sym("t_ahead")
        return ca.Function("next_state", [x, u, p, t_ahead], [self._stage(x, u, p, t_ahead)])

    def rollout_function(self) -> ca.Function:
        """(x0, U (4, N), p) -> X (10, N+1): the model rolled out under a plan's inputs."""
        n, lay = self.n_stages, self.layout
        step = self.next_state_function()
        x_in, p_in, u_seq = ca.MX.sym("x0", NX), ca.MX.sym("p", lay.size), ca.MX.sym("U", NU, n)
        traj, x_k = [x_in], x_in
        for k in range(n):
            x_k = step(x_k, u_seq[:, k], p_in, k * self.settings.step_s)
            traj.append(x_k)
        return ca.Function("rollout", [x_in, u_seq, p_in], [ca.horzcat(*traj)])

    def cold_start(self, x0, p, u_ref):
        """The plan vector of the input reference held over the horizon, rolled out from x0."""
        n = self.n_stages
        x_roll = self.rollout_function()(x0, ca.repmat(u_ref, 1, n), p)
        parts = []
        for k in range(n):
            parts += [x_roll[:, k], u_ref]
        parts.append(x_roll[:, n])
        parts.append(ca.DM.zeros(self.separation.n_vars))
        return ca.vertcat(*parts)

    def qp_terms(self, w_bar, x0, p, resting=0) -> dict:
        """The Gauss-Newton QP in the step d = w - w_bar around the shifted plan w_bar (MX):

            min 1/2 d' H d + g' d   s.t.  d_x0 = r0,  A d = gap,  lo <= d_u <= hi

        (with separation constraints the last rows of A and gap are the separation rows,
        inequalities A_s d >= gap_s, and lo, hi go on to bound the slacks' steps), with
        ``a`` the dynamics Jacobian rows [A_k B_k -I], ``lbx``/``ubx`` the same bounds on
        all of w (hpipm's form), ``a_model`` the interaction now and ``u_ref`` the input
        reference. With ``resting`` (1: the vehicle rests on the floor) the first input's body
        rates are bounded to zero: a resting vehicle cannot tilt, and asking it to winds up
        the firmware's rate loop and takes the mixer's headroom from the thrust."""
        n, lay = self.n_stages, self.layout
        stages = self.stage_function().map(n, "serial")
        a_model = self.interaction_function()(x0, p)
        u_ref = self.u_ref(a_model + p[lay.a_sigma])
        xs, us = self._split(w_bar)
        t_ahead = ca.DM(self.settings.step_s * np.arange(n)).T
        x_next, a_all, b_all = stages(ca.horzcat(*xs[:n]), ca.horzcat(*us), p, t_ahead)
        rows, gaps, refs = [], [], []
        for k in range(n):
            row = [a_all[:, k * NX : (k + 1) * NX], b_all[:, k * NU : (k + 1) * NU], -ca.MX.eye(NX)]
            if k > 0:
                row.insert(0, ca.MX(NX, k * (NX + NU)))
            tail = self.n_w - (k + 1) * (NX + NU) - NX
            if tail > 0:
                row.append(ca.MX(NX, tail))
            rows.append(ca.horzcat(*row))
            gaps.append(xs[k + 1] - x_next[:, k])
            refs += [self.x_ref(p, k), u_ref]
        refs += [self.x_ref(p, n), ca.DM.zeros(self.separation.n_vars)]
        g = ca.mtimes(ca.MX(self.hessian()), w_bar - ca.vertcat(*refs))
        g = g + ca.vertcat(ca.DM.zeros(self.separation.base), self.separation.linear_cost())
        lo_u, hi_u = self.input_bounds()
        free_rates = ca.vertcat(1.0, ca.repmat(1.0 - resting, 3, 1))
        lo_0, hi_0 = ca.DM(lo_u) * free_rates, ca.DM(hi_u) * free_rates
        lo = ca.vertcat(lo_0 - us[0], *[lo_u - uk for uk in us[1:]])
        hi = ca.vertcat(hi_0 - us[0], *[hi_u - uk for uk in us[1:]])
        r0 = x0 - xs[0]
        free = ca.MX(np.full(NX, np.inf))
        lbw, ubw = [r0], [r0]
        for k in range(n):
            lbw += [lo[NU * k : NU * (k + 1)], -free]
            ubw += [hi[NU * k : NU * (k + 1)], free]
        if self.separation.n_rows:
            blocks = [p[lay.neighbour(m)] for m in range(self.separation.n_nb)]
            sep_rows, sep_gap, sep_lo, sep_hi = self.separation.terms(
                w_bar,
                ca.horzcat(*[b[NB_POS] for b in blocks]),
                ca.horzcat(*[b[NB_VEL] for b in blocks]),
                ca.horzcat(*[b[NB_PRESENT] for b in blocks]),
            )
            rows.append(sep_rows)
            gaps.append(sep_gap)
            lo, hi = ca.vertcat(lo, sep_lo), ca.vertcat(hi, sep_hi)
            lbw.append(sep_lo)
            ubw.append(sep_hi)
        return {
            "g": g,
            "a": ca.vertcat(*rows),
            "gap": ca.vertcat(*gaps),
            "r0": r0,
            "lo": lo,
            "hi": hi,
            "lbx": ca.vertcat(*lbw),
            "ubx": ca.vertcat(*ubw),
            "a_model": a_model,
            "u_ref": u_ref,
        }

    def hpipm(self, a_sparsity: ca.Sparsity) -> ca.Function:
        """hpipm (casadi's conic interface) on the QP of :meth:`qp_terms`: the bounded QP when
        the clamped KKT solves of groundstation/control/kkt.py find no certified solution.
        With separation constraints, casadi's active-set qrqp (the slacks' rows are not in
        hpipm's stage-wise form)."""
        n = self.n_stages
        sparsity = {"h": self.hessian().sparsity(), "a": a_sparsity}
        if self.separation.n_rows:  # the slack rows break hpipm's stage structure
            return ca.conic(
                "qp",
                "qrqp",
                sparsity,
                {
                    "print_iter": False,
                    "print_header": False,
                    "error_on_fail": False,
                    "max_iter": 200,
                },
            )
        return ca.conic(
            "qp",
            "hpipm",
            sparsity,
            {
                "N": n,
                "nx": [NX] * (n + 1),
                "nu": [NU] * n + [0],
                "ng": [0] * (n + 1),
                "hpipm": {"mode": "speed_abs", "iter_max": 50},
                "error_on_fail": False,
            },
        )
