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
_NO_ACCEL = np.zeros(3)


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
    a_model: np.ndarray  # the model's interaction acceleration at x0 [m/s^2, world]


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

    def hover_input(self, u_ref: np.ndarray | None) -> np.ndarray:
        """Hover thrust (the input reference when known, else m g within bounds), zero rates."""
        lo, hi = self.builder.input_bounds()
        model = self.builder.model
        thrust = model.mass_kg * model.gravity_m_s2
        if u_ref is not None and np.isfinite(u_ref[0]):
            thrust = float(u_ref[0])
        return np.r_[min(max(thrust, lo[0]), hi[0]), 0.0, 0.0, 0.0]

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
        packed = np.concatenate([x0, params])
        if not np.isfinite(packed).all():
            return self._fallback(
                plan, t_s, None, STATUS_FAILED, self._ms(start), 0, False, plan, _NO_ACCEL
            )
        xp = ca.DM(packed)
        phi = 0.0 if plan is None else (t_s - plan.t_s) / self.step
        if plan is None or not 0.0 <= phi <= 1.0:
            w_prev, phi = self.fn.cold_start(xp), 0.0
        else:
            w_prev = plan.w
        rti = self.settings.mode == "rti"
        max_iter = 1 if rti else self.settings.max_iterations
        iterations, ok, w = 0, True, w_prev
        a_model = u_ref = None
        while iterations < max_iter:
            w, step_norm, ok, a_model, u_ref = self._sqp_step(w, phi, xp, need_norm=not rti)
            iterations += 1
            phi = 0.0
            if not ok or step_norm < self.settings.tolerance:
                break
        solve_ms = self._ms(start)
        if ok:
            new_plan = MpcPlan(t_s, w, self.n, self.step)
            u0 = np.asarray(w[NX : NX + NU].nonzeros())
            if solve_ms <= deadline_ms:
                return MpcResult(u0, STATUS_OK, solve_ms, iterations, True, new_plan, a_model)
            return self._fallback(
                plan, t_s, u_ref, STATUS_LATE, solve_ms, iterations, True, new_plan, a_model
            )
        return self._fallback(
            plan,
            t_s,
            u_ref,
            STATUS_FAILED,
            solve_ms,
            iterations,
            False,
            plan,
            a_model if a_model is not None else _NO_ACCEL,
        )

    def _ms(self, start: float) -> float:
        return 1e3 * (self.clock() - start)

    def _sqp_step(self, w_prev: ca.DM, phi: float, xp: ca.DM, need_norm: bool):
        """One Gauss-Newton QP: (new plan vector, max |step|, success, a_model, u_ref).

        The QP without input bounds is solved inside ``qp_data`` (a KKT solve); hpipm solves
        the bounded QP only when that solution leaves the bounds."""
        g, a, gap, lbx, ubx, w_bar, w_new, violation, a_dm, u_dm = self.fn.qp_data(w_prev, phi, xp)
        a_model, u_ref = np.asarray(a_dm.nonzeros()), np.asarray(u_dm.nonzeros())
        ok = True
        if not float(violation) <= 1e-9:
            solver = self.fn.solver
            sol = solver(h=self._hessian, g=g, a=a, lba=gap, uba=gap, lbx=lbx, ubx=ubx)
            ok = bool(solver.stats().get("success", False))
            w_new = w_bar + sol["x"]
        if not ok or not w_new.is_regular():
            return w_prev, np.inf, False, a_model, u_ref
        step_norm = float(ca.norm_inf(w_new - w_bar)) if need_norm else 0.0
        return w_new, step_norm, True, a_model, u_ref

    def _fallback(self, plan, t_s, u_ref, status, solve_ms, iterations, qp_ok, keep, a_model):
        u = plan.input_at(t_s) if plan is not None else None
        if u is None or not np.all(np.isfinite(u)):
            return MpcResult(
                self.hover_input(u_ref), STATUS_HOVER, solve_ms, iterations, qp_ok, keep, a_model
            )
        return MpcResult(np.array(u), status, solve_ms, iterations, qp_ok, keep, a_model)
