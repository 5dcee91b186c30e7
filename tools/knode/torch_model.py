"""Torch mirror of ``models.knode.KnodeResidual`` (same parameterisation) and its export.

Only the weights and biases are trainable; the input normalisation and output scales are
fixed buffers taken from the initial ``KnodeResidual``. ``to_residual`` returns the numpy /
casadi model with the trained values, which ``models.knode.save_knode`` writes.
"""

from __future__ import annotations

import torch
from torch import nn

from models.knode import KnodeResidual, from_arrays

from .physics_torch import FlowFrameT


class KnodeTorch(nn.Module):
    """The KNODE-DW residual in torch, float64."""

    def __init__(self, residual: KnodeResidual) -> None:
        super().__init__()
        self.arch = residual.arch
        self.register_buffer("input_mean", torch.as_tensor(residual.input_mean.copy()))
        self.register_buffer("input_std", torch.as_tensor(residual.input_std.copy()))
        self.branches = nn.ModuleDict()
        for br in residual.branches:
            layers = nn.ModuleList()
            for w, b in zip(br.weights, br.biases, strict=True):
                lin = nn.Linear(w.shape[1], w.shape[0], dtype=torch.float64)
                with torch.no_grad():
                    lin.weight.copy_(torch.as_tensor(w.copy()))
                    lin.bias.copy_(torch.as_tensor(b.copy()))
                layers.append(lin)
            self.branches[br.spec.name] = layers
            self.register_buffer(f"{br.spec.name}_scale", torch.as_tensor(br.output_scale.copy()))

    def branch_outputs(self, name: str, z, r, v_axial) -> torch.Tensor:
        """Raw branch outputs (..., n_out) [N or N m] before the gate and rotation."""
        h = (torch.stack((z, r, v_axial), dim=-1) - self.input_mean) / self.input_std
        layers = self.branches[name]
        for lin in layers[:-1]:
            h = torch.tanh(lin(h))
        return getattr(self, f"{name}_scale") * layers[-1](h)

    def force(self, ff: FlowFrameT) -> torch.Tensor:
        """Residual force [N] (..., 3), world frame."""
        y = self.branch_outputs("force", ff.z, ff.r, ff.v_axial)
        return ff.gate[..., None] * (y[..., 0:1] * ff.e1 + y[..., 1:2] * ff.e3)

    def torque(self, ff: FlowFrameT) -> torch.Tensor:
        """Residual torque [N m] (..., 3), world frame; zeros without a torque branch."""
        if "torque" not in self.branches:
            return torch.zeros_like(ff.e1)
        y = self.branch_outputs("torque", ff.z, ff.r, ff.v_axial)
        return ff.gate[..., None] * y[..., 0:1] * torch.linalg.cross(ff.e3, ff.e1, dim=-1)

    def accel(self, ff: FlowFrameT, mass) -> torch.Tensor:
        """Residual acceleration [m/s^2] (..., 3); mass broadcast to the leading axes."""
        return self.force(ff) / torch.as_tensor(mass, dtype=ff.z.dtype)[..., None]

    def to_residual(self, metadata: dict | None = None) -> KnodeResidual:
        arrays = {}
        for name, layers in self.branches.items():
            for i, lin in enumerate(layers):
                arrays[f"{name}.w{i}"] = lin.weight.detach().cpu().numpy().copy()
                arrays[f"{name}.b{i}"] = lin.bias.detach().cpu().numpy().copy()
            arrays[f"{name}.output_scale"] = getattr(self, f"{name}_scale").cpu().numpy().copy()
        return from_arrays(
            self.arch,
            arrays,
            self.input_mean.cpu().numpy(),
            self.input_std.cpu().numpy(),
            metadata,
        )
