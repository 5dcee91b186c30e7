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

    def terms(self, w_bar, neighbours):
        """(rows (n_rows, n_w) MX, right-hand sides, lo, hi (n_rows)) around plan w_bar, in
        the step d = w - w_bar: rows d >= rhs, lo <= d_s <= hi; ``neighbours(t_ahead)`` gives
        the neighbour symbols at t_ahead into the horizon (the first n_nb are the closest)."""
        s = self.settings
        n_w = self.base + self.n_vars
        scale = ca.DM([1.0 / s.xy_m, 1.0 / s.xy_m, 1.0 / s.z_m])
        slacks = w_bar[self.base :]
        rows, rhs = [], []
        for k in range(1, self.n_stages + 1):
            col = k * (NX + NU) + POS.start
            pick = ca.DM(ca.Sparsity.triplet(3, n_w, [0, 1, 2], [col, col + 1, col + 2]), 1.0)
            p_bar = w_bar[col : col + 3]
            for m, nb in enumerate(neighbours(k * self.step_s)[: self.n_nb]):
                r = (k - 1) * self.n_nb + m
                u = scale * (p_bar - nb.position)
                e = u / ca.sqrt(ca.sumsqr(u) + NORM_EPS**2)
                normal = nb.present * scale * e  # absent: a row of its slack alone
                b = ca.if_else(nb.present > 0.5, 1.0 + ca.dot(normal, nb.position), ABSENT_B)
                own = ca.DM(ca.Sparsity.triplet(1, n_w, [0], [self.base + r]), 1.0)
                rows.append(ca.mtimes(normal.T, ca.MX(pick)) + ca.MX(own))
                rhs.append(b - ca.dot(normal, p_bar) - slacks[r])
        return ca.vertcat(*rows), ca.vertcat(*rhs), -slacks, BIG - slacks
