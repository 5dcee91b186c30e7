"""Separation constraints of the OCP: each predicted position outside an ellipsoid around each
neighbour's predicted position, linearised to half-spaces and softened by exact-penalty slacks.

For stage k = 1..N and each of the ``neighbours`` closest neighbour slots m (settings), with
the neighbour at q_km (its position carried at constant velocity, as in the model) and
D = diag(1/xy_m, 1/xy_m, 1/z_m), the ellipsoid is ||D (p - q)|| < 1. About the shifted plan's
position p̄_k, with e the unit direction of D (p̄_k - q_km), the tangent half-space at the
ellipsoid point q + D^-1 e,

    n' p >= b,   n = D e,   b = 1 + n' q,

contains no point of the ellipsoid (n'(x - q) = e' D (x - q) <= ||D (x - q)||), so keeping it
keeps the vehicle outside. Softened with a slack s >= 0,

    n' p + s >= b,

and the cost adds ``penalty_l1`` s + ``penalty_l2`` s^2: an exact penalty (Nocedal and Wright,
Numerical Optimization, 2nd ed., section 17.2): with penalty_l1 above the constraint's
multiplier the soft solution is the hard one whenever the hard problem is feasible, and the QP
is feasible whatever the neighbours do. The clamped KKT solve (groundstation/control/kkt.py)
holds the slacks' bounds as it holds the input bounds and each row as an equality while it is
active (its multiplier certifies it), and drops it while it is inactive (its value certifies
that). An absent neighbour's rows read s >= ``ABSENT_B`` (always satisfied, coupled to no
position).

The slacks live at the end of the plan vector w, after x_N: s_r for row r = (k - 1) M + m.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.state import NU, NX, POS

BIG = 1e3  # upper bound of s (ellipsoid units): a finite bound for the clamp algebra
ABSENT_B = -BIG / 2  # right-hand side of an absent neighbour's rows
NORM_EPS = 1e-3  # regularises |D (p - q)| when the two positions coincide


class SeparationRows:
    """The rows, bounds and cost terms of the separation constraints of one OCP."""

    def __init__(self, n_stages: int, max_neighbours: int, settings, step_s: float) -> None:
        self.n_stages = n_stages
        self.n_nb = min(settings.neighbours, max_neighbours) if settings.on else 0
        self.settings = settings
        self.step_s = step_s
        self.base = n_stages * (NX + NU) + NX  # where the slacks start in w

    @property
    def n_rows(self) -> int:
        return self.n_stages * self.n_nb

    @property
    def n_vars(self) -> int:
        return self.n_rows

    def slack_index(self) -> np.ndarray:
        """Positions of the slacks s_0, s_1, ... in w."""
        return self.base + np.arange(self.n_vars)

    def hessian_diag(self) -> np.ndarray:
        return np.full(self.n_rows, 2.0 * self.settings.penalty_l2)

    def linear_cost(self) -> np.ndarray:
        return np.full(self.n_rows, self.settings.penalty_l1)

    def clamp_start(self) -> tuple[np.ndarray, np.ndarray]:
        """Clamp entries of a fresh plan: the slacks at their lower bound 0, rows inactive."""
        return -np.ones(self.n_rows), np.zeros(self.n_rows)

    def row_function(self) -> ca.Function:
        """(p_bar, q0, v, present, t_ahead, s_bar) -> (n, rhs): one row n' d_p + d_s >= rhs
        in the step d around the plan's position p_bar and slack s_bar, for a neighbour at
        q0 now moving at v (world, m and m/s), t_ahead [s] into the horizon (SX)."""
        s = self.settings
        p_bar, q0, v = ca.SX.sym("p_bar", 3), ca.SX.sym("q0", 3), ca.SX.sym("v", 3)
        present, t_ahead, s_bar = ca.SX.sym("present"), ca.SX.sym("t"), ca.SX.sym("s_bar")
        scale = ca.DM([1.0 / s.xy_m, 1.0 / s.xy_m, 1.0 / s.z_m])
        q = q0 + t_ahead * v
        u = scale * (p_bar - q)
        e = u / ca.sqrt(ca.sumsqr(u) + NORM_EPS**2)
        normal = present * scale * e  # absent: a row of its slack alone
        b = ca.if_else(present > 0.5, 1.0 + ca.dot(normal, q), ABSENT_B)
        return ca.Function(
            "separation_row",
            [p_bar, q0, v, present, t_ahead, s_bar],
            [normal, b - ca.dot(normal, p_bar) - s_bar],
        )

    def position_index(self) -> np.ndarray:
        """(n_rows, 3): where in w the position of each row's stage sits."""
        stride, m = NX + NU, self.n_nb
        stages = np.repeat(np.arange(1, self.n_stages + 1), m)
        return (stages * stride + POS.start)[:, None] + np.arange(3)[None, :]

    def terms(self, w_bar, position, velocity, present):
        """(rows (n_rows, n_w) MX, right-hand sides, lo, hi (n_rows)) around plan w_bar, in
        the step d = w - w_bar: rows d >= rhs, lo <= d_s <= hi. ``position``, ``velocity``
        (3, M) and ``present`` (1, M) are the n_nb closest neighbours' now (the first n_nb
        neighbour slots of groundstation/control/ocp.py's ParamLayout), carried at constant
        velocity over the horizon. One mapped SX function computes every row."""
        n_rows, n_w = self.n_rows, self.base + self.n_vars
        index = self.position_index()
        p_bar = ca.reshape(w_bar[index.ravel().tolist()], 3, n_rows)
        stages = self.n_stages
        t_ahead = ca.DM(np.repeat(self.step_s * np.arange(1, stages + 1), self.n_nb)).T
        s_bar = w_bar[self.base :]
        normal, rhs = self.row_function().map(n_rows)(
            p_bar,
            ca.repmat(position, 1, stages),
            ca.repmat(velocity, 1, stages),
            ca.repmat(present, 1, stages),
            t_ahead,
            s_bar.T,
        )
        # row r holds n_r at its stage's position columns and 1 at its slack's column
        rows = np.repeat(np.arange(n_rows), 4)
        cols = np.c_[index, self.base + np.arange(n_rows)].ravel()
        ccs = np.lexsort((rows, cols))  # casadi's nonzero order: by column, then row
        sparsity = ca.Sparsity.triplet(n_rows, n_w, rows[ccs].tolist(), cols[ccs].tolist())
        values = ca.reshape(ca.vertcat(normal, ca.DM.ones(1, n_rows)), 4 * n_rows, 1)
        matrix = ca.MX(sparsity, values[ccs.tolist()])
        return matrix, rhs.T, -s_bar, BIG - s_bar
