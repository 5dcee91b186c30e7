"""Real-time NMPC: the per-tick function of :mod:`groundstation.control.tick` and the bounded
QP, with failure handling.

Two modes: ``rti`` (one QP per call: SQP real-time iteration) for flight, ``converge`` (full
Gauss-Newton SQP steps until the step is below ``tolerance``) for offline evaluation. The
warm start is the previous plan shifted by the time elapsed since it was made.

A warm start whose dynamics defects exceed ``DEFECT_RESET`` (an iterate gone astray: in
normal flight the largest defect stays below 0.1, in 1 m reference steps below 4.4) is
replaced by the cold start in the same tick.

The bounded QP of each SQP step: the per-tick function solves it with the previous plan's
active input bounds held (clamped) and certifies the result (groundstation/control/kkt.py);
without a certificate the solve is repeated with the corrected clamp vector up to
``qp_resolves`` times (settings). If that has not certified it either, ``rti`` takes the last
re-solve, its inputs within their bounds (``qp_path`` "inexact": a real-time iteration
continues the active-set corrections over the next ticks from the corrected clamp vector, as
RTI schemes with an iteration-limited QP solver do), and ``converge`` asks hpipm (casadi's
conic interface), whose active set is re-solved once more to certify and polish it.

Failure handling never raises and never returns NaN: a failed QP, a non-finite solution or a
solve over its deadline returns the previous plan's input at the current time
(``fallback_plan``), and once that plan has run out, a hover input (``hover``). A solve
that ends after its deadline still returns its own plan's input (``late``): it comes from
the newest state, so it beats the previous plan (counted as a late tick by the caller).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from groundstation.control.kkt import clamp_of
from groundstation.control.ocp import OcpBuilder
from groundstation.control.tick import SCALARS, Buffers
from models.state import NU, NX

STATUS_OK = "ok"
STATUS_LATE = "late"
STATUS_FAILED = "fallback_plan"
STATUS_HOVER = "hover"
DEFECT_RESET = 10.0  # largest dynamics defect of a warm start that is kept [m, m/s, 1]
_NO_ACCEL = np.zeros(3)
_S = {name: i for i, name in enumerate(SCALARS)}


@dataclass(frozen=True)
class MpcPlan:
    """A solved plan starting at t_s: w = [x_0, u_0, ..., x_N] then the separation slacks, if
    any (numpy, owned by the plan), step step_s; ``clamp`` the active bounds (+1 upper, -1
    lower, 0 free; N * 4 inputs, then the slacks) and separation rows (1 active)."""

    t_s: float
    w: np.ndarray
    n_stages: int
    step_s: float
    clamp: np.ndarray | None = None
    inexact: int = 0  # consecutive plans from uncertified QP solutions, this one included

    @cached_property
    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        flat = np.asarray(self.w, dtype=float).ravel()
        n = self.n_stages
        body = flat[: n * (NX + NU)].reshape(n, NX + NU)
        last = flat[n * (NX + NU) : n * (NX + NU) + NX]  # separation slacks follow x_N
        return np.vstack([body[:, :NX], last]), body[:, NX:]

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
    qp_path: str = "kkt"  # kkt (certified at once) | resolve | inexact | hpipm | none
    plan_reset: bool = False  # the warm start was reset to the cold start (tick.py)


@dataclass(frozen=True)
class SolverFunctions:
    """The casadi functions of one controller (compiled or interpreted)."""

    tick: ca.Function
    resolve: ca.Function
    hpipm: ca.Function


class Mpc:
    """The solver of one vehicle. Its only memory is the :class:`MpcPlan` passed in and out;
    its buffers are scratch space, overwritten by every call (one caller at a time)."""

    def __init__(
        self,
        builder: OcpBuilder,
        functions: SolverFunctions,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.builder = builder
        self.settings = builder.settings
        self.clock = clock
        self.n = builder.n_stages
        self.step = builder.settings.step_s
        self.fn = functions
        self.io = Buffers(functions.tick)
        t = self.io.arrays
        self.inputs = {k: t[k] for k in functions.tick.name_in()}
        self.resolver = Buffers(
            functions.resolve, {k: t[k] for k in ("a", "g", "r0", "gap", "lo", "hi", "w_bar")}
        )
        # hpipm through its ordinary call: its buffer interface returned stale solutions here
        # (casadi 3.8), and its generated code does not load (casadi_hpipm_dense_transfer)
        self._hess = builder.hessian()
        self._a_sparsity = functions.tick.sparsity_out("a")
        self._index = builder.bounded_index()
        self._n_rows = builder.separation.n_rows
        self._lo, self._hi = builder.input_bounds()
        self._no_clamp = builder.clamp_start()

    def hover_input(self, u_ref: np.ndarray | None) -> np.ndarray:
        """Hover thrust (the input reference when known, else m g within bounds), zero rates."""
        model = self.builder.model
        thrust = model.mass_kg * model.gravity_m_s2
        if u_ref is not None and np.isfinite(u_ref[0]):
            thrust = float(u_ref[0])
        return np.r_[min(max(thrust, self._lo[0]), self._hi[0]), 0.0, 0.0, 0.0]

    def solve(self, plan: MpcPlan | None, t_s: float, deadline_ms: float = np.inf) -> MpcResult:
        """Solve at t_s on the tick inputs already in ``self.inputs`` (all but w_prev, clamp
        and the phi/cold scalars, which come from ``plan``)."""
        start = self.clock()
        ins, out = self.inputs, self.io.arrays
        phi = 0.0 if plan is None else (t_s - plan.t_s) / self.step
        if plan is None or not 0.0 <= phi <= 1.0:
            ins["scal"][_S["phi"]], ins["scal"][_S["cold"]] = 0.0, 1.0
            ins["clamp"][:] = self._no_clamp
        else:
            ins["scal"][_S["phi"]], ins["scal"][_S["cold"]] = phi, 0.0
            ins["w_prev"][:] = plan.w
            ins["clamp"][:] = plan.clamp if plan.clamp is not None else self._no_clamp
        max_iter = 1 if self.settings.mode == "rti" else self.settings.max_iterations
        cold = ins["scal"][_S["cold"]] > 0.5
        iterations, ok, path, reset_now = 0, False, "none", False
        while iterations < max_iter:
            self.io.call()
            iterations += 1
            if not out["info"][1] > 0.5:  # a non-finite state, reference or estimate
                return self._fallback(plan, t_s, None, STATUS_FAILED, start, 0, False, plan, None)
            if out["info"][3] > DEFECT_RESET and not ins["scal"][_S["cold"]] > 0.5:
                ins["scal"][_S["phi"]], ins["scal"][_S["cold"]] = 0.0, 1.0  # a stale plan:
                ins["clamp"][:] = self._no_clamp  # linearise around a roll-out instead
                self.io.call()
                reset_now = True
            streak = plan.inexact if plan is not None else 0
            w, clamp, path = self._bounded(streak < self.settings.qp_inexact_ticks)
            ok = w is not None and bool(np.isfinite(w).all())
            if not ok or max_iter == 1:
                break
            step_norm = float(np.max(np.abs(w - out["w_bar"])))
            if step_norm < self.settings.tolerance:
                break
            ins["w_prev"][:] = w
            ins["clamp"][:] = clamp
            ins["scal"][_S["phi"]], ins["scal"][_S["cold"]] = 0.0, 0.0
        solve_ms = 1e3 * (self.clock() - start)
        a_model, u_ref = out["a_model"].copy(), out["u_ref"]
        reset = (bool(out["info"][2] > 0.5) and not cold) or reset_now
        if not ok:
            return self._fallback(
                plan, t_s, u_ref, STATUS_FAILED, start, iterations, False, plan, a_model, solve_ms
            )
        streak = (plan.inexact if plan is not None else 0) + 1 if path == "inexact" else 0
        new_plan = MpcPlan(t_s, w, self.n, self.step, clamp, streak)
        if solve_ms <= deadline_ms:
            u0 = w[NX : NX + NU].copy()
            return MpcResult(
                u0, STATUS_OK, solve_ms, iterations, True, new_plan, a_model, path, reset
            )
        # over its deadline: the new plan is still built on the newest state, so its input in
        # force when the solve ended beats the older plan's (and a first plan beats a hover)
        u_late = new_plan.input_at(t_s + solve_ms * 1e-3)
        u_late = w[NX : NX + NU] if u_late is None else u_late
        return MpcResult(
            u_late.copy(), STATUS_LATE, solve_ms, iterations, True, new_plan, a_model, path, reset
        )

    def _bounded(self, inexact_ok: bool):
        """The bounded QP's solution after a tick call: (w, clamp, path), w None on failure.
        ``inexact_ok``: an uncertified solution may be taken (rti only). Copies, so that the
        plan owns its arrays."""
        out = self.io.arrays
        if out["info"][0] == 0.0:
            return out["w"].copy(), out["clamp_next"].copy(), "kkt"
        res = self.resolver.arrays
        res["clamp"][:] = out["clamp_next"]
        for _ in range(self.settings.qp_resolves):
            self.resolver.call()
            if res["changes"][0] == 0.0:
                return res["w"].copy(), res["clamp_next"].copy(), "resolve"
            res["clamp"][:] = res["clamp_next"]
        if inexact_ok and self.settings.mode == "rti":
            if self.settings.qp_resolves == 0:
                return out["w"].copy(), out["clamp_next"].copy(), "inexact"
            return res["w"].copy(), res["clamp_next"].copy(), "inexact"
        t = self.io.arrays
        sol, success = self.general_qp()
        if not success:
            if self.settings.mode == "rti":  # the tick's own solution: bounded, consistent
                return out["w"].copy(), out["clamp_next"].copy(), "inexact"
            return None, None, "hpipm"
        x = np.asarray(sol["x"], dtype=float).ravel()
        lam_x = np.asarray(sol["lam_x"], dtype=float).ravel()[self._index]
        lam_a = np.asarray(sol["lam_a"], dtype=float).ravel()
        rows = lam_a[len(lam_a) - self._n_rows :] if self._n_rows else None
        res["clamp"][:] = clamp_of(lam_x, rows)
        self.resolver.call()  # polish hpipm's active set and certify it
        if res["changes"][0] == 0.0:
            return res["w"].copy(), res["clamp_next"].copy(), "hpipm"
        return t["w_bar"] + x, res["clamp"].copy(), "hpipm"

    def general_qp(self) -> tuple[dict, bool]:
        """The last tick's bounded QP through hpipm (qrqp with separation rows): its solution
        (casadi's dict: x the step d, lam_x, lam_a) and whether the solver succeeded."""
        t = self.io.arrays
        upper = t["gap"].copy()
        if self._n_rows:  # the separation rows are inequalities: row d >= gap
            upper[-self._n_rows :] = np.inf
        sol = self.fn.hpipm(
            h=self._hess,
            g=t["g"],
            a=ca.DM(self._a_sparsity, t["a"]),
            lba=t["gap"],
            uba=upper,
            lbx=t["lbx"],
            ubx=t["ubx"],
        )
        return sol, bool(self.fn.hpipm.stats().get("success", False))

    def _fallback(
        self,
        plan,
        t_s,
        u_ref,
        status,
        start,
        iterations,
        qp_ok,
        keep,
        a_model,
        solve_ms=None,
        path="none",
    ):
        if solve_ms is None:
            solve_ms = 1e3 * (self.clock() - start)
        a_model = _NO_ACCEL if a_model is None else a_model
        u = plan.input_at(t_s) if plan is not None else None
        if u is None or not np.all(np.isfinite(u)):
            u, status = self.hover_input(u_ref), STATUS_HOVER
        else:
            u = np.array(u)
        return MpcResult(u, status, solve_ms, iterations, qp_ok, keep, a_model, path)
