"""One-step model x_k+1 = RK4(f_nom + f_DW + residual) in torch, and the training loss.

The state integrated is the lower vehicle's [p, v, q] (10) or, for a residual with a torque
branch trained on 13-state data, [p, v, q, w]; the sources' positions ride along in the RK4
state at constant velocity (as the MPC propagates them), their attitude held. The DW term
uses the controller constant set. With 13 states the body rates follow the commanded rates
through a first-order lag of time constant ``rate_time_constant_s`` (a stand-in for the
onboard rate loop, which the log does not describe) plus J^-1 times the DW and residual
torques (body frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from models import params
from models.integrators import rk4
from models.params import DownwashParams
from models.state import NX, NX_PLANT, POS, QUAT, RATES, VEL

from .dataset import Samples
from .physics_torch import (
    dw_wrench_t,
    flow_frame_t,
    quat_derivative_t,
    rotation_t,
    velocity_derivative_t,
)
from .torch_model import KnodeTorch


@dataclass(frozen=True)
class Batch:
    """Torch tensors of :class:`Samples` (float64)."""

    x0: torch.Tensor
    u: torch.Tensor
    x1: torch.Tensor
    top_p: torch.Tensor
    top_v: torch.Tensor
    top_q: torch.Tensor
    top_mask: torch.Tensor
    mass: torch.Tensor
    dt: torch.Tensor

    @staticmethod
    def of(s: Samples) -> Batch:
        def t(a):
            return torch.as_tensor(np.ascontiguousarray(a, dtype=float))

        return Batch(t(s.x0), t(s.u), t(s.x1), t(s.top_p), t(s.top_v), t(s.top_q),
                     t(s.top_mask), t(s.mass), t(s.dt))  # fmt: skip

    def rows(self, idx: torch.Tensor) -> Batch:
        return Batch(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))


@dataclass(frozen=True)
class OneStepModel:
    """``kind``: "nominal" (f_nom), "dw" (+ DW), "knode_dw" (+ DW + residual)."""

    kind: str
    residual: KnodeTorch | None = None
    dw: DownwashParams | None = None
    nx: int = NX
    gravity: float = 9.81
    inertia: tuple[float, float, float] = (1.43e-5, 1.43e-5, 2.89e-5)
    rate_time_constant_s: float = 0.03

    @staticmethod
    def build(
        kind: str,
        residual: KnodeTorch | None = None,
        nx: int = NX,
        dw: DownwashParams | None = None,
        **kw,
    ) -> OneStepModel:
        """``dw``: the DW constants of the physics term (default: the controller set)."""
        vp = params.crazyflie()
        return OneStepModel(
            kind,
            residual if kind == "knode_dw" else None,
            dw or params.downwash("controller"),
            nx,
            params.environment().gravity_m_s2,
            tuple(vp.inertia_kg_m2),
            **kw,
        )

    def _external(self, x, top_p, b: Batch):
        """Summed DW (+ residual) force and torque [N, N m] on the lower vehicle, world."""
        zeros = torch.zeros_like(x[..., POS])
        if self.kind == "nominal":
            return zeros, zeros
        ff = flow_frame_t(x[:, None, POS], x[:, None, VEL], top_p, b.top_q, self.dw)
        force, torque = dw_wrench_t(ff, self.dw)
        if self.residual is not None:
            force = force + self.residual.force(ff)
            torque = torque + self.residual.torque(ff)
        m = b.top_mask[..., None]
        return (force * m).sum(1), (torque * m).sum(1)

    def derivative(self, s: torch.Tensor, b: Batch) -> torch.Tensor:
        nx, k = self.nx, b.top_p.shape[1]
        x = s[:, :nx]
        top_p = s[:, nx:].reshape(-1, k, 3)
        force, torque = self._external(x, top_p, b)
        q = x[:, QUAT]
        vdot = velocity_derivative_t(q, b.u[:, 0], b.mass, self.gravity) + force / b.mass[:, None]
        parts = [x[:, VEL], vdot]
        if nx == NX:
            parts.append(quat_derivative_t(q, b.u[:, 1:4]))
        else:
            w = x[:, RATES]
            tau_body = (rotation_t(q).transpose(-1, -2) @ torque[..., None])[..., 0]
            inertia = torch.as_tensor(self.inertia, dtype=s.dtype)
            wdot = (b.u[:, 1:4] - w) / self.rate_time_constant_s + tau_body / inertia
            parts += [quat_derivative_t(q, w), wdot]
        parts.append(b.top_v.reshape(-1, 3 * k))
        return torch.cat(parts, dim=-1)

    def step(self, b: Batch) -> torch.Tensor:
        """Predicted x_k+1 (B, nx)."""
        s0 = torch.cat([b.x0[:, : self.nx], b.top_p.reshape(b.top_p.shape[0], -1)], dim=-1)
        s1 = rk4(self.derivative, s0, b, b.dt[:, None])
        return s1[:, : self.nx]


def row_weights(nx: int, position: float, velocity: float, attitude: float, rates: float):
    """Per-row loss weights of the state (10 or 13 rows)."""
    w = [position] * 3 + [velocity] * 3 + [attitude] * 4 + ([rates] * 3 if nx == NX_PLANT else [])
    return torch.as_tensor(w, dtype=torch.float64)


def weighted_loss(pred: torch.Tensor, b: Batch, weights: torch.Tensor) -> torch.Tensor:
    """Weighted MSE of the one-step error divided by dt (rate units: m/s, m/s^2, 1/s, ...)."""
    nx = pred.shape[1]
    err = (pred - b.x1[:, :nx]) / b.dt[:, None]
    return torch.mean((err * err) @ weights) / torch.sum(weights)


def velocity_derivative_error(pred: torch.Tensor, b: Batch) -> torch.Tensor:
    """(B, 3) predicted minus measured mean velocity derivative over the step [m/s^2]."""
    return (pred[:, VEL] - b.x1[:, VEL]) / b.dt[:, None]
