"""Torch forms of the vehicle and DW models, for training the KNODE-DW residual.

Built from the component functions of ``models.rotation`` and the pointwise physics of
``models.downwash`` (jet speed, drag pressure, gates, disc quadrature), which are plain
arithmetic and accept torch tensors; only the vector geometry (sums over axes) is torch here.
Tensors are float64 with leading batch axes; quaternions xyzw; world frame unless stated.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from models.downwash import disc_quadrature, drag_pressure, gate
from models.params import DownwashParams
from models.rotation import (
    body_z_components,
    quat_derivative_components,
    rotation_components,
)


class FlowFrameT(NamedTuple):
    """Flow-frame quantities of a pair (see ``models.downwash.FlowFrameNp``), torch."""

    z: torch.Tensor
    r: torch.Tensor
    v_axial: torch.Tensor
    e1: torch.Tensor
    e3: torch.Tensor
    xa: torch.Tensor
    xb: torch.Tensor
    gate: torch.Tensor
    a: torch.Tensor  # source body x axis (world)
    b: torch.Tensor  # source body y axis (world)


def rotation_t(q: torch.Tensor) -> torch.Tensor:
    """R(q) (B -> W) for quaternions (..., 4) -> (..., 3, 3)."""
    rows = rotation_components(q.unbind(-1))
    return torch.stack([torch.stack(row, dim=-1) for row in rows], dim=-2)


def flow_frame_t(p_low, v_low, p_top, q_top, dw: DownwashParams) -> FlowFrameT:
    """Flow frame of (lower, source) pairs; shapes (..., 3) and q_top (..., 4)."""
    eps = dw.gates.smoothing_m
    rot = rotation_t(q_top)
    a, b, e3 = rot[..., :, 0], rot[..., :, 1], -rot[..., :, 2]
    dp = p_low - p_top
    z = (dp * e3).sum(-1)
    xa = (dp * a).sum(-1)
    xb = (dp * b).sum(-1)
    r = torch.sqrt(xa * xa + xb * xb + eps * eps)
    e1 = (xa[..., None] * a + xb[..., None] * b) / r[..., None]
    dist = torch.sqrt((dp * dp).sum(-1) + eps * eps)
    v_axial = (v_low * e3).sum(-1)
    return FlowFrameT(z, r, v_axial, e1, e3, xa, xb, gate(z, dist, dw), a, b)


def dw_wrench_t(ff: FlowFrameT, dw: DownwashParams) -> tuple[torch.Tensor, torch.Tensor]:
    """DW force [N] and torque [N m] (..., 3), world frame, as ``pair_wrench_np``."""
    pts, w = disc_quadrature(dw.quadrature, dw.disc_radius_m)
    pts = torch.as_tensor(pts, dtype=ff.z.dtype)
    w = torch.as_tensor(w, dtype=ff.z.dtype)
    eps = dw.gates.smoothing_m
    ra = ff.xa[..., None] + pts[:, 0]
    rb = ff.xb[..., None] + pts[:, 1]
    r = torch.sqrt(ra * ra + rb * rb + eps * eps)
    pw = drag_pressure(ff.z[..., None], r, ff.v_axial[..., None], dw) * w * ff.gate[..., None]
    force = pw.sum(-1)[..., None] * ff.e3
    torque = (pw * pts[:, 0]).sum(-1)[..., None] * ff.b - (pw * pts[:, 1]).sum(-1)[..., None] * ff.a
    return force, torque


def velocity_derivative_t(q, thrust, mass, gravity: float) -> torch.Tensor:
    """Nominal v_dot (paper eq. 2) [m/s^2] without external terms; q (..., 4), thrust (...)."""
    zb = body_z_components(q.unbind(-1))
    scale = thrust / mass
    return torch.stack((scale * zb[0], scale * zb[1], scale * zb[2] - gravity), dim=-1)


def quat_derivative_t(q, w) -> torch.Tensor:
    """q_dot = 1/2 G(q)^T w for body rates w (..., 3) [rad/s]."""
    return torch.stack(quat_derivative_components(q.unbind(-1), w.unbind(-1)), dim=-1)
