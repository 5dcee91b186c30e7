"""Real-time NMPC on top of the Gauss-Newton QP of :mod:`groundstation.control.ocp`.

Two modes: ``rti`` (one QP per call: SQP real-time iteration) for flight, ``converge`` (full
Gauss-Newton SQP steps until the step is below ``tolerance``) for offline evaluation. The
warm start is the previous plan shifted by the time elapsed since it was made. Plans stay in
casadi's own matrices between calls; numpy copies are made only when asked for.

Failure handling never raises and never returns NaN: a failed QP, a non-finite solution or a
solve over its deadline returns the previous plan's input at the current time
(``fallback_plan`` / ``late_fallback``), and once that plan has run out, a hover input
(``hover``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from groundstation.control.ocp import OcpBuilder, QpFunctions
from models.state import NU, NX

STATUS_OK = "ok"
STATUS_LATE = "late_fallback"
STATUS_FAILED = "fallback_plan"
STATUS_HOVER = "hover"


@dataclass(frozen=True)
class MpcPlan:
    """A solved plan starting at t_s: w = [x_0, u_0, ..., x_N] (casadi DM), step step_s."""

    t_s: float
    w: ca.DM
    n_stages: int
    step_s: float

    @cached_property
    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        flat = np.asarray(self.w.nonzeros())
        n = self.n_stages
        body = flat[: n * (NX + NU)].reshape(n, NX + NU)
        return np.vstack([body[:, :NX], flat[n * (NX + NU) :]]), body[:, NX:]

    @property
    def states(self) -> np.ndarray:
        """Predicted states (N+1, 10)."""
        return self._arrays[0]

    @property
    def inputs(self) -> np.ndarray:
        """Planned inputs (N, 4)."""
        return self._arrays[1]

    def input_at(self, t_s: float) -> np.ndarray | None:
        """The planned input in force at t_s, or None once the plan has run out."""
        k = int(np.floor((t_s - self.t_s) / self.step_s + 1e-9))
        if 0 <= k < self.n_stages:
            return self.inputs[k]
        return None


@dataclass(frozen=True)
class MpcResult:
    """The input to apply now, with what the caller needs to see."""

    u: np.ndarray  # [thrust N, wx, wy, wz rad/s]
    status: str
    solve_ms: float
    iterations: int
    qp_ok: bool
    plan: MpcPlan | None  # the plan now in force (None when hovering without one)


class Mpc:
    """The solver of one vehicle. Its only memory is the :class:`MpcPlan` passed in and out."""

    def __init__(
        self,
        builder: OcpBuilder,
        functions: QpFunctions | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.builder = builder
        self.settings = builder.settings
        self.fn = functions or builder.build()
        self.clock = clock
        self.n = builder.n_stages
        self.step = builder.settings.step_s
        self._hessian = self.fn.hessian

    def cold_start(self, x0: np.ndarray, params: np.ndarray) -> ca.DM:
        """Reference inputs rolled out from x0, as a plan vector."""
        u_ref = np.asarray(params[self.builder.layout.u_ref])
        us = np.tile(u_ref, (self.n, 1))
        xs = np.array(self.fn.rollout(x0, us.T, params)).T
        w = np.concatenate([np.c_[xs[:-1], us].ravel(), xs[-1]])
        return ca.DM(w)

    def hover_input(self, params: np.ndarray) -> np.ndarray:
        u = np.array(params[self.builder.layout.u_ref], dtype=float)
        lo, hi = self.builder.input_bounds()
        if not np.isfinite(u[0]):
            u[0] = 0.5 * (lo[0] + hi[0])
        u[0] = min(max(u[0], lo[0]), hi[0])
        u[1:] = 0.0
        return u

    def solve(
        self,
        plan: MpcPlan | None,
        x0: np.ndarray,
        params: np.ndarray,
        t_s: float,
        deadline_ms: float = np.inf,
    ) -> MpcResult:
        """Solve at time t_s from measured state x0 with flat runtime parameters."""
        start = self.clock()
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(params))):
            return self._fallback(
                plan, t_s, params, STATUS_FAILED, 1e3 * (self.clock() - start), 0, False, plan
            )
        x0_dm, p_dm = ca.DM(x0), ca.DM(params)
        phi = 0.0 if plan is None else (t_s - plan.t_s) / self.step
        if plan is None or not 0.0 <= phi <= 1.0:
            w_prev, phi = self.cold_start(x0, params), 0.0
        else:
            w_prev = plan.w
        iterations, ok, w = 0, True, w_prev
        max_iter = 1 if self.settings.mode == "rti" else self.settings.max_iterations
        while iterations < max_iter:
            w, step_norm, ok = self._sqp_step(w, phi, x0_dm, p_dm)
            iterations += 1
            phi = 0.0
            if not ok or step_norm < self.settings.tolerance:
                break
        solve_ms = 1e3 * (self.clock() - start)
        if ok:
            new_plan = MpcPlan(t_s, w, self.n, self.step)
            u0 = np.asarray(w[NX : NX + NU].nonzeros())
            if solve_ms <= deadline_ms:
                return MpcResult(u0, STATUS_OK, solve_ms, iterations, True, new_plan)
            return self._fallback(
                plan, t_s, params, STATUS_LATE, solve_ms, iterations, True, new_plan
            )
        return self._fallback(plan, t_s, params, STATUS_FAILED, solve_ms, iterations, False, plan)

    def _sqp_step(self, w_prev: ca.DM, phi: float, x0: ca.DM, p: ca.DM):
        """One Gauss-Newton QP: returns (new plan vector, max |step|, success)."""
        g, a, gap, lbx, ubx, lbx_free, ubx_free, w_bar = self.fn.qp_data(w_prev, phi, x0, p)
        solver = self.fn.solver
        sol = solver(h=self._hessian, g=g, a=a, lba=gap, uba=gap, lbx=lbx_free, ubx=ubx_free)
        ok = bool(solver.stats().get("success", False))
        w_new = w_bar + sol["x"]
        if not ok or float(self.fn.bounds_violation(w_new)) > 1e-9:
            sol = solver(h=self._hessian, g=g, a=a, lba=gap, uba=gap, lbx=lbx, ubx=ubx)
            ok = bool(solver.stats().get("success", False))
            w_new = w_bar + sol["x"]
        if not ok or not w_new.is_regular():
            return w_prev, np.inf, False
        return w_new, float(ca.norm_inf(sol["x"])), True

    def _fallback(self, plan, t_s, params, status, solve_ms, iterations, qp_ok, keep):
        u = plan.input_at(t_s) if plan is not None else None
        if u is None or not np.all(np.isfinite(u)):
            return MpcResult(
                self.hover_input(params), STATUS_HOVER, solve_ms, iterations, qp_ok, keep
            )
        return MpcResult(np.array(u), status, solve_ms, iterations, qp_ok, keep)
