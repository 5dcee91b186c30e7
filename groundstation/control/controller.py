"""One vehicle's controller: the L1 module (L1 variants) feeding the NMPC of its variant.

``VehicleController.step`` takes the vehicle's own state, its neighbours' states, the time and
the reference over the horizon, and returns a command with its diagnostics. Its memory is the
:class:`ControllerState` passed in and out, so a run can be replayed step by step. This is
what each controller process of the runtime runs; it is equally usable from a notebook.

States are 10-vectors [p (m, world), v (m/s, world), q (xyzw, body to world)].
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from groundstation.control.codegen import compiled
from groundstation.control.l1 import L1Adaptation, L1State
from groundstation.control.model import PairResidual, PredictionModel
from groundstation.control.mpc import Mpc, MpcPlan, SolverFunctions
from groundstation.control.ocp import OcpBuilder
from groundstation.control.settings import ControllerSettings
from groundstation.control.tick import SCALARS, TickBuilder
from models import params as model_params
from models.state import NX, POS

NEIGHBOUR_CAPACITY = 8  # neighbour rows the compiled tick ranks; more are pre-ranked here
_S = {name: i for i, name in enumerate(SCALARS)}


@dataclass(frozen=True)
class ControllerState:
    """Everything a controller remembers between steps."""

    plan: MpcPlan | None
    l1: L1State | None
    last_u: np.ndarray  # the command sent at the previous step [N, rad/s]
    a_model: np.ndarray = field(default_factory=lambda: np.zeros(3))  # last interaction [m/s^2]


@dataclass(frozen=True)
class ControlOutput:
    """A command and its diagnostics."""

    u: np.ndarray  # [thrust N, wx, wy, wz rad/s], body rates in the body frame
    status: str  # ok | late | fallback_plan | hover
    solve_ms: float
    iterations: int
    a_model: np.ndarray  # modelled interaction acceleration now [m/s^2, world]
    a_sigma: np.ndarray  # L1 disturbance estimate in the model [m/s^2, world]
    plan: MpcPlan | None  # predicted trajectory: plan.states (N+1, 10)
    qp_path: str = "kkt"  # how the QP was solved: kkt | inexact | resolve | hpipm | none
    plan_reset: bool = False  # the warm start was reset to the cold start (tick.py)


class VehicleController:
    """The controller of one vehicle, built once (code generation is cached).

    One ``step`` is one call of the compiled per-tick function (groundstation/control/tick.py)
    through preallocated buffers, plus, only when input bounds become active or inactive, the
    clamped re-solve or hpipm (groundstation/control/mpc.py). The buffers are scratch space:
    a controller serves one caller at a time, and everything it returns is its own copy."""

    def __init__(
        self,
        name: str,
        settings: ControllerSettings,
        mass_kg: float,
        command_period_s: float,
        residual: PairResidual | None = None,
        compile_code: bool = True,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if settings.downwash_model == "knode_dw" and residual is None:
            raise ValueError(f"{name}: variant {settings.variant} needs a KNODE-DW residual")
        gravity = model_params.environment().gravity_m_s2
        self.name = name
        self.command_period_s = command_period_s
        self.settings = settings
        self.mass = mass_kg
        self.gravity = gravity
        model = PredictionModel(
            mass_kg,
            gravity,
            settings.downwash_model,
            settings.downwash_params(),
            residual if settings.downwash_model == "knode_dw" else None,
        )
        self.builder = OcpBuilder(settings, model)
        self.layout = self.builder.layout
        self.l1 = None
        if settings.uses_l1:
            self.l1 = L1Adaptation(
                settings.l1,
                mass_kg,
                gravity,
                settings.l1.max_period_s,
                self.builder.input_bounds(),
                settings.floor_z_m + settings.floor_margin_m,
            )
        self.functions = self._functions(compile_code)
        self.mpc = Mpc(self.builder, self.functions.solver, clock=clock)
        self._in = self.mpc.inputs
        self._out = self.mpc.io.arrays
        self._nb = self._in["nb"].reshape(NEIGHBOUR_CAPACITY, NX)
        self._nb[:] = np.nan
        self._nb_used = NEIGHBOUR_CAPACITY  # rows of the buffer that may hold a neighbour
        self._ref = self._in["ref"].reshape(settings.horizon_steps + 1, 6)
        self._no_l1 = L1State().as_vector()

    def _functions(self, compile_code: bool) -> ControllerFunctions:
        tick = TickBuilder(self.builder, self.l1, NEIGHBOUR_CAPACITY).build()
        resolve = TickBuilder(self.builder, None).kkt.resolve_function(tick.sparsity_out("a"))
        if compile_code:
            tick, resolve = compiled(tick), compiled(resolve)
        solver = SolverFunctions(tick, resolve, self.builder.hpipm(tick.sparsity_out("a")))
        return ControllerFunctions(
            solver, self.builder.interaction_function(), self.builder.rollout_function()
        )

    def initial_state(self) -> ControllerState:
        hover = np.r_[self.mass * self.gravity, 0.0, 0.0, 0.0]
        return ControllerState(None, self.l1.initial() if self.l1 else None, hover)

    def neighbour_rows(self, own: np.ndarray, neighbours: Sequence[np.ndarray]) -> list:
        """The closest ``max_neighbours`` neighbour states (10 each); a neighbour with a
        non-finite state is unknown and left out (the compiled tick does the same)."""
        return self._closest(own, neighbours, self.settings.max_neighbours)

    @staticmethod
    def _closest(own: np.ndarray, neighbours: Sequence[np.ndarray], count: int) -> list:
        known = [n for n in neighbours if np.all(np.isfinite(n))]
        ranked = sorted(known, key=lambda n: float(np.linalg.norm(n[POS] - own[POS])))
        return [np.asarray(n, dtype=float) for n in ranked[:count]]

    def step(
        self,
        state: ControllerState,
        own: np.ndarray,
        neighbours: Sequence[np.ndarray],
        t_s: float,
        reference: np.ndarray,
        yaw_rad: float = 0.0,
        deadline_ms: float | None = None,
        measured_t_s: float | None = None,
    ) -> tuple[ControllerState, ControlOutput]:
        """One control step at t_s. ``own`` is the measured state (10), ``neighbours`` the
        others' (10 each, any order; non-finite: unknown); ``reference`` is (N+1, 6) [p, v]
        at t_s + k step_s; ``deadline_ms`` bounds the solve (default: the command period;
        inf: none); ``measured_t_s`` is when ``own`` was measured (default t_s): the L1 module
        adapts once per new measurement."""
        if deadline_ms is None:
            deadline_ms = 1e3 * self.command_period_s
        ins = self._in
        ins["x"][:] = own
        self._set_neighbours(own, neighbours)
        self._ref[:] = reference
        t_meas = t_s if measured_t_s is None else measured_t_s
        scal = ins["scal"]
        scal[_S["yaw_rad"]] = yaw_rad
        scal[_S["t_meas_s"]] = t_meas
        age = t_s - t_meas + self.settings.actuation_delay_s
        scal[_S["age_s"]] = age if self.settings.predict_delay else 0.0
        l1_state = state.l1
        fresh = l1_state is not None and t_meas > l1_state.t_s
        scal[_S["fresh"]] = 1.0 if fresh else 0.0
        ins["l1"][:] = l1_state.as_vector() if l1_state is not None else self._no_l1
        ins["u_last"][:] = state.last_u
        ins["a_prev"][:] = state.a_model
        result = self.mpc.solve(state.plan, t_s, deadline_ms)
        if fresh:
            l1_state = L1State.from_vector(self._out["l1_out"].copy())
        out = ControlOutput(
            result.u,
            result.status,
            result.solve_ms,
            result.iterations,
            result.a_model,
            self._out["a_sigma"].copy(),
            result.plan,
            result.qp_path,
            result.plan_reset,
        )
        return ControllerState(result.plan, l1_state, result.u, result.a_model), out

    def _set_neighbours(self, own, neighbours: Sequence[np.ndarray]) -> None:
        k = len(neighbours)
        if k > NEIGHBOUR_CAPACITY:
            neighbours = self._closest(np.asarray(own, float), neighbours, NEIGHBOUR_CAPACITY)
            k = len(neighbours)
        if k:
            self._nb[:k] = neighbours
        if k < self._nb_used:
            self._nb[k : self._nb_used] = np.nan
        self._nb_used = k


@dataclass(frozen=True)
class ControllerFunctions:
    """The casadi functions of one controller: the solver's, and two for inspection."""

    solver: SolverFunctions
    interaction: object  # (x, p) -> modelled interaction acceleration now [m/s^2, world]
    rollout: object  # (x0, U (4, N), p) -> X (10, N+1)
