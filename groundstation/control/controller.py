"""One vehicle's controller: the L1 module (L1 variants) feeding the NMPC of its variant.

``VehicleController.step`` takes the vehicle's own state, its neighbours' states, the time and
the reference over the horizon, and returns a command with its diagnostics. Its memory is the
:class:`ControllerState` passed in and out, so a run can be replayed step by step. This is
what each controller process of the runtime runs; it is equally usable from a notebook.

States are 10-vectors [p (m, world), v (m/s, world), q (xyzw, body to world)].
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from groundstation.control.codegen import compiled
from groundstation.control.l1 import L1Adaptation, L1State
from groundstation.control.model import PairResidual, PredictionModel
from groundstation.control.mpc import Mpc, MpcPlan
from groundstation.control.ocp import OcpBuilder
from groundstation.control.settings import ControllerSettings
from models import params as model_params
from models.integrators import rk4
from models.nominal import f_nom_np
from models.rotation import body_z_components
from models.state import POS, QUAT, VEL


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
    status: str  # ok | late_fallback | fallback_plan | hover
    solve_ms: float
    iterations: int
    a_model: np.ndarray  # modelled interaction acceleration now [m/s^2, world]
    a_sigma: np.ndarray  # L1 disturbance estimate in the model [m/s^2, world]
    plan: MpcPlan | None  # predicted trajectory: plan.states (N+1, 10)


class VehicleController:
    """The controller of one vehicle, built once (code generation is cached)."""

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
            model_params.downwash(settings.downwash_set),
            residual if settings.downwash_model == "knode_dw" else None,
        )
        self.builder = OcpBuilder(settings, model)
        functions = self.builder.build()
        if compile_code:
            functions = dataclasses.replace(functions, qp_data=compiled(functions.qp_data))
        self.mpc = Mpc(self.builder, functions, clock=clock)
        self.layout = self.builder.layout
        self.l1 = None
        if settings.uses_l1:
            self.l1 = L1Adaptation(settings.l1, mass_kg, gravity, settings.l1.max_period_s)

    def initial_state(self) -> ControllerState:
        hover = np.r_[self.mass * self.gravity, 0.0, 0.0, 0.0]
        return ControllerState(None, self.l1.initial() if self.l1 else None, hover)

    def neighbour_rows(self, own: np.ndarray, neighbours: Sequence[np.ndarray]) -> list:
        """The closest ``max_neighbours`` neighbour states (10 each); a neighbour with a
        non-finite state is unknown and left out."""
        known = [n for n in neighbours if np.all(np.isfinite(n))]
        ranked = sorted(known, key=lambda n: float(np.linalg.norm(n[POS] - own[POS])))
        return [np.asarray(n, dtype=float) for n in ranked[: self.settings.max_neighbours]]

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
        """One control step at t_s. ``reference`` is (N+1, 6) [p, v] at t_s + k step_s;
        ``deadline_ms`` bounds the solve (default: the command period; inf: none);
        ``measured_t_s`` is when ``own`` was measured (default t_s): the L1 module adapts
        once per new measurement."""
        if deadline_ms is None:
            deadline_ms = 1e3 * self.command_period_s
        own = np.asarray(own, dtype=float)
        rows = self.neighbour_rows(own, neighbours)
        l1_state = state.l1
        t_meas = t_s if measured_t_s is None else measured_t_s
        fresh = self.l1 is not None and bool(np.all(np.isfinite(own))) and t_meas > l1_state.t_s
        if fresh:
            body_z = np.array(body_z_components(tuple(own[QUAT])))
            l1_state = self.l1.update(l1_state, t_meas, own[VEL], body_z, float(state.last_u[0]))
        a_sigma = l1_state.disturbance_estimate if l1_state is not None else np.zeros(3)
        age = t_s - t_meas + self.settings.actuation_delay_s
        if self.settings.predict_delay and age > 0.0 and np.all(np.isfinite(own)):
            own = self._predict(own, state, age, a_sigma)
            rows = [np.r_[r[POS] + age * r[VEL], r[VEL], r[QUAT]] for r in rows]

        params = self.layout.pack(reference, yaw_rad, a_sigma, rows)
        result = self.mpc.solve(state.plan, own, params, t_s, deadline_ms)
        if fresh:
            l1_state = self.l1.with_model(l1_state, result.a_model)
        out = ControlOutput(
            result.u,
            result.status,
            result.solve_ms,
            result.iterations,
            result.a_model,
            a_sigma,
            result.plan,
        )
        return ControllerState(result.plan, l1_state, result.u, result.a_model), out

    def _predict(
        self, own: np.ndarray, state: ControllerState, age_s: float, a_sigma: np.ndarray
    ) -> np.ndarray:
        """The measured state carried forward by its age plus the actuation delay [s], under
        the last command and the last modelled accelerations (delay compensation)."""
        a_ext = state.a_model + a_sigma

        def f(x, u):
            return f_nom_np(x, u, self.mass, self.gravity, a_ext)

        x = rk4(f, own, state.last_u, age_s)
        x[QUAT] /= np.linalg.norm(x[QUAT])
        return x
