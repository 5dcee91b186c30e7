"""The Gauss-Newton QP of :mod:`groundstation.control.ocp` solved by clamp-and-resolve: one
sparse LDL^T of its KKT matrix (casadi's linear solver, in the generated code) with a given
set of inputs clamped at their bounds, and the KKT certificate of the result.

The QP (in the step d around the shifted plan) has equality constraints A_eq d = b (initial
state, dynamics and, when configured, the separation rows of groundstation/control/
separation.py), a diagonal Hessian H and box bounds on the inputs (and the separation slacks,
handled as inputs below) only. A clamp vector c
(one entry per input: +1 held at its upper bound, -1 at its lower bound, 0 free) fixes the
clamped inputs, d = F y + z with F = diag(f) (f = 0 at clamped inputs, 1 elsewhere) and z the
clamped values, and leaves the equality-constrained QP in y

    [ F H F + (I - F) + eps I    F A_eq' ] [ y   ]   [ -F g         ]
    [ A_eq F                     -eps I  ] [ lam ] = [ b - A_eq z   ]

(the clamped rows read y_i = 0), whose bound multipliers are mu = -(H d + g + A_eq' lam) at
the clamped inputs (0 at the free ones). The matrix is quasi-definite for every c, so the
factorisation needs no pivoting, and its sparsity does not depend on c: one symbolic
factorisation serves every clamp vector. Because the QP is convex, d is its solution with the
bounds exactly when the KKT conditions hold (Nocedal and Wright, Numerical Optimization, 2nd
ed., theorem 16.4): every free input within its bounds, mu >= 0 at an upper and mu <= 0 at a
lower bound. ``clamp_next`` is c corrected where a condition fails (violating free inputs
clamped, wrong-signed multipliers released: the primal-dual active-set update of
Hintermueller, Ito and Kunisch, SIAM J. Optim. 13(3), 2003) and ``changes`` the number of
corrections: 0 certifies the solution. With c from the previous tick the certificate usually
holds at once; when it does not, the caller resolves with ``clamp_next`` a bounded number of
times and then asks hpipm (groundstation/control/mpc.py). No QP iteration is written here:
only the linear solve of casadi and the optimality test.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.state import NU, NX

EPS = 1e-9  # quasi-definite regularisation (H + eps I, -eps I)
TOL_PRIMAL = 1e-7  # bound violation a free input may have [N, rad/s]
TOL_DUAL = 1e-7  # wrong-signed multiplier accepted (cost units per input unit)


class ClampedKkt:
    """The clamped KKT solve of one OCP (sizes and the Hessian from its OcpBuilder)."""

    def __init__(self, builder) -> None:
        self.n = builder.n_stages
        self.n_w = builder.n_w
        self.hess = builder.hessian()
        self.index = builder.bounded_index()
        self.sep = builder.separation
        n_u = len(self.index)
        self.select = ca.DM(
            ca.Sparsity.triplet(n_u, self.n_w, list(range(n_u)), [int(i) for i in self.index]),
            1.0,
        )

    def solve(self, a_mat, g, r0, gap, lo, hi, clamp):
        """(d, clamp_next, changes) for the QP terms of OcpBuilder.qp_terms (MX). ``clamp``
        holds one entry per bounded variable, then one per separation row (1: active)."""
        n_w, n_b, n_rows = self.n_w, len(self.index), self.sep.n_rows
        clamp_b, active = clamp[:n_b], clamp[n_b:]
        m = ca.fabs(clamp_b)
        bound = 0.5 * (1.0 + clamp_b) * hi + 0.5 * (1.0 - clamp_b) * lo  # where m = 1
        e = ca.MX(self.select)
        f = 1.0 - ca.mtimes(e.T, m)  # 0 at the clamped variables, 1 elsewhere (n_w)
        z = ca.mtimes(e.T, m * bound)
        fix_x0 = ca.horzcat(ca.MX.eye(NX), ca.MX(NX, n_w - NX))
        n_dyn = a_mat.shape[0] - n_rows
        a_eq = ca.vertcat(fix_x0, a_mat)
        b = ca.vertcat(r0, gap)
        if n_rows:  # an inactive separation row reads 0 = 0 (its multiplier is 0)
            a_sep = ca.mtimes(ca.diag(active), a_mat[n_dyn:, :])
            a_eq = ca.vertcat(fix_x0, a_mat[:n_dyn, :], a_sep)
            b = ca.vertcat(r0, gap[:n_dyn], active * gap[n_dyn:])
        n_eq = a_eq.shape[0]
        h = ca.MX(ca.diag(self.hess))
        a_f = ca.mtimes(a_eq, ca.diag(f))
        kkt = ca.blockcat(
            [
                [ca.diag(f * h + (1.0 - f) + EPS), a_f.T],
                [a_f, -EPS * ca.MX.eye(n_eq)],
            ]
        )
        rhs = ca.vertcat(-f * g, b - ca.mtimes(a_eq, z))
        order = self.order()
        solution = ca.MX(n_w + n_eq, 1)
        solution[order] = ca.solve(kkt[order, order], rhs[order], "ldl")
        d = f * solution[:n_w] + z
        lam = solution[n_w:]
        mu = -ca.mtimes(e, h * d + g + ca.mtimes(a_eq.T, lam)) * m
        du = ca.mtimes(e, d)
        upper, lower, free = clamp_b > 0.5, clamp_b < -0.5, 1.0 - m
        keep_up = upper * (mu >= -TOL_DUAL)
        keep_lo = lower * (mu <= TOL_DUAL)
        add_up = free * (du > hi + TOL_PRIMAL)
        add_lo = free * (du < lo - TOL_PRIMAL)
        clamp_next = keep_up + add_up - keep_lo - add_lo
        if n_rows:  # row multiplier lam = -mu of n'p + s >= b: active while lam <= 0
            rows = ca.mtimes(a_mat[n_dyn:, :], d)
            rhs_rows = gap[n_dyn:]
            stays = active * (lam[n_eq - n_rows :] <= TOL_DUAL)
            joins = (1.0 - active) * (rows < rhs_rows - TOL_PRIMAL)
            clamp_next = ca.vertcat(clamp_next, stays + joins)
        changes = ca.sum1(ca.fabs(clamp_next - clamp))
        # the bounded variables within their bounds exactly (certified: within TOL_PRIMAL)
        d_clipped = d + ca.mtimes(e.T, ca.fmin(ca.fmax(du, lo), hi) - du)
        return d_clipped, clamp_next, changes

    def order(self) -> list[int]:
        """A stage-by-stage ordering of the KKT unknowns [y, lam] (banded: the LDL^T factor
        has almost no fill-in)."""
        n, stride = self.n, NX + NU
        fix, gap = self.n_w, self.n_w + NX
        sep, n_nb = self.sep, self.sep.n_nb
        first_row = gap + n * NX
        order = list(range(0, NX)) + list(range(fix, fix + NX))
        for k in range(n):
            order += list(range(k * stride + NX, (k + 1) * stride))  # u_k
            order += list(range(gap + k * NX, gap + (k + 1) * NX))  # dynamics multiplier k
            order += list(range((k + 1) * stride, (k + 1) * stride + NX))  # x_{k+1}
            for r in range(k * n_nb, (k + 1) * n_nb):  # separation rows of x_{k+1}
                order += [sep.base + r, first_row + r]
        return order

    def resolve_function(self, a_sparsity: ca.Sparsity) -> ca.Function:
        """(a, g, r0, gap, lo, hi, clamp, w_bar) -> (w, clamp_next, changes): the solve again
        with another clamp vector, on QP terms the per-tick function already computed."""
        n_u, n_rows = len(self.index), self.sep.n_rows
        a = ca.MX.sym("a", a_sparsity)
        g, r0 = ca.MX.sym("g", self.n_w), ca.MX.sym("r0", NX)
        gap = ca.MX.sym("gap", self.n * NX + n_rows)
        lo, hi = ca.MX.sym("lo", n_u), ca.MX.sym("hi", n_u)
        clamp = ca.MX.sym("clamp", n_u + n_rows)
        w_bar = ca.MX.sym("w_bar", self.n_w)
        d, clamp_next, changes = self.solve(a, g, r0, gap, lo, hi, clamp)
        return ca.Function(
            "resolve",
            [a, g, r0, gap, lo, hi, clamp, w_bar],
            [w_bar + d, clamp_next, changes],
            ["a", "g", "r0", "gap", "lo", "hi", "clamp", "w_bar"],
            ["w", "clamp_next", "changes"],
        )


def clamp_of(
    lam_x_inputs: np.ndarray, lam_rows: np.ndarray | None = None, threshold: float = 1e-9
) -> np.ndarray:
    """The clamp vector of a bound multiplier vector (casadi's sign: + upper) and of the
    separation rows' multipliers (nonzero: active)."""
    bounds = np.where(lam_x_inputs > threshold, 1.0, np.where(lam_x_inputs < -threshold, -1.0, 0.0))
    if lam_rows is None:
        return bounds
    return np.r_[bounds, (np.abs(lam_rows) > threshold).astype(float)]
