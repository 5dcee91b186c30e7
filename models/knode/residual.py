"""The KNODE-DW residual's architecture, weights and numpy / casadi forms (see the package)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import casadi as ca
import numpy as np

from models.downwash import FlowFrameCa, FlowFrameNp, flow_frame_ca, flow_frame_np
from models.params import DownwashParams

MODEL_FORMAT = "knode-dw-residual"
MODEL_VERSION = 1
INPUT_NAMES = ("z_m", "r_m", "v_axial_m_s")
BRANCH_OUTPUTS = {"force": ("radial_n", "axial_n"), "torque": ("tilt_n_m",)}
DEFAULT_OUTPUT_SCALE = {"force": 0.1, "torque": 1e-3}

BranchName = Literal["force", "torque"]


class KnodeModelError(ValueError):
    """A KNODE-DW model file is unusable: names the file and the problem."""

    def __init__(self, file: str | Path, reason: str) -> None:
        self.file = str(file)
        self.reason = reason
        super().__init__(f"{self.file}: {reason}")


@dataclass(frozen=True)
class BranchSpec:
    name: BranchName
    hidden: tuple[int, ...]

    @property
    def n_out(self) -> int:
        return len(BRANCH_OUTPUTS[self.name])

    def layer_shapes(self) -> list[tuple[int, int]]:
        """(out, in) of each weight matrix, input layer first."""
        sizes = [len(INPUT_NAMES), *self.hidden, self.n_out]
        return list(zip(sizes[1:], sizes[:-1], strict=True))


@dataclass(frozen=True)
class KnodeArchitecture:
    """Branch MLPs with tanh hidden layers on the flow-frame inputs."""

    name: str
    branches: tuple[BranchSpec, ...]

    def branch(self, name: BranchName) -> BranchSpec | None:
        return next((b for b in self.branches if b.name == name), None)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "activation": "tanh",
            "inputs": list(INPUT_NAMES),
            "branches": [
                {"name": b.name, "hidden": list(b.hidden), "outputs": list(BRANCH_OUTPUTS[b.name])}
                for b in self.branches
            ],
        }


def architecture(name: str, hidden: tuple[int, ...] | None = None) -> KnodeArchitecture:
    """The KNODE-DW paper's sizes: ``hardware`` (1 branch, 4 tanh, forces) or ``simulation``
    (2 branches of 9: forces and torques); ``hidden`` overrides every branch's hidden sizes."""
    presets: dict[str, tuple[tuple[BranchName, tuple[int, ...]], ...]] = {
        "hardware": (("force", (4,)),),
        "simulation": (("force", (9,)), ("torque", (9,))),
    }
    if name not in presets:
        raise ValueError(f"unknown KNODE-DW architecture {name!r}; choose from {sorted(presets)}")
    return KnodeArchitecture(
        name, tuple(BranchSpec(b, tuple(hidden) if hidden else h) for b, h in presets[name])
    )


@dataclass(frozen=True)
class BranchWeights:
    spec: BranchSpec
    weights: tuple[np.ndarray, ...]  # (out, in) per layer
    biases: tuple[np.ndarray, ...]  # (out,) per layer
    output_scale: np.ndarray  # (n_out,) [N] or [N m]

    def eval_np(self, h: np.ndarray) -> np.ndarray:
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = np.tanh(h @ w.T + b)
        return self.output_scale * (h @ self.weights[-1].T + self.biases[-1])

    def eval_ca(self, h):
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = ca.tanh(ca.mtimes(ca.DM(w), h) + ca.DM(b))
        y = ca.mtimes(ca.DM(self.weights[-1]), h) + ca.DM(self.biases[-1])
        return ca.DM(self.output_scale) * y


def _frozen(a: Any) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class KnodeResidual:
    """A KNODE-DW residual with its weights; ``metadata`` is the JSON beside the weights."""

    arch: KnodeArchitecture
    input_mean: np.ndarray  # (3,) [m, m, m/s]
    input_std: np.ndarray  # (3,)
    branches: tuple[BranchWeights, ...]
    metadata: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def has_torque(self) -> bool:
        return any(b.spec.name == "torque" for b in self.branches)

    def _branch(self, name: BranchName) -> BranchWeights | None:
        return next((b for b in self.branches if b.spec.name == name), None)

    # numpy form (broadcasts over leading axes)

    def _inputs_np(self, ff: FlowFrameNp) -> np.ndarray:
        x = np.stack([np.asarray(ff.z), np.asarray(ff.r), np.asarray(ff.v_axial)], axis=-1)
        return (x - self.input_mean) / self.input_std

    def force_np(self, ff: FlowFrameNp) -> np.ndarray:
        """Residual force [N] (..., 3), world frame."""
        y = self._branch("force").eval_np(self._inputs_np(ff))
        g = np.asarray(ff.gate)[..., None]
        return g * (y[..., 0:1] * ff.e1 + y[..., 1:2] * ff.e3)

    def torque_np(self, ff: FlowFrameNp) -> np.ndarray:
        """Residual torque [N m] (..., 3), world frame; zeros without a torque branch."""
        branch = self._branch("torque")
        if branch is None:
            return np.zeros(np.shape(ff.e1))
        y = branch.eval_np(self._inputs_np(ff))
        e2 = np.cross(ff.e3, ff.e1)
        return np.asarray(ff.gate)[..., None] * y[..., 0:1] * e2

    def accel_np(self, ff: FlowFrameNp, mass_kg) -> np.ndarray:
        """Residual acceleration [m/s^2] (..., 3), world frame, of the lower vehicle."""
        return self.force_np(ff) / np.asarray(mass_kg, dtype=float)[..., None]

    def pair_accel_np(self, p_low, v_low, p_top, rot_top, dw: DownwashParams, mass_kg):
        """Residual acceleration from positions: rot_top (..., 3, 3) the source's R (B -> W)."""
        return self.accel_np(flow_frame_np(p_low, v_low, p_top, rot_top, dw), mass_kg)

    def team_accel_np(self, positions, velocities, rotations, dw: DownwashParams, masses_kg):
        """Residual accelerations (N, 3) of N vehicles, summed over all sources (paper eq. 1)."""
        positions = np.asarray(positions, dtype=float)
        n = positions.shape[0]
        ff = flow_frame_np(
            np.broadcast_to(positions[:, None, :], (n, n, 3)),
            np.broadcast_to(np.asarray(velocities, dtype=float)[:, None, :], (n, n, 3)),
            np.broadcast_to(positions[None, :, :], (n, n, 3)),
            np.broadcast_to(np.asarray(rotations, dtype=float)[None], (n, n, 3, 3)),
            dw,
        )
        force = self.force_np(ff) * (1.0 - np.eye(n))[..., None]
        return np.sum(force, axis=1) / np.asarray(masses_kg, dtype=float).reshape(n, 1)

    # casadi form (plain SX/MX arithmetic from the weights)

    def _inputs_ca(self, ff: FlowFrameCa):
        x = ca.vertcat(ff.z, ff.r, ff.v_axial)
        return (x - ca.DM(self.input_mean)) / ca.DM(self.input_std)

    def force_ca(self, ff: FlowFrameCa):
        y = self._branch("force").eval_ca(self._inputs_ca(ff))
        return ff.gate * (y[0] * ff.e1 + y[1] * ff.e3)

    def torque_ca(self, ff: FlowFrameCa):
        branch = self._branch("torque")
        if branch is None:
            return ca.DM.zeros(3)
        y = branch.eval_ca(self._inputs_ca(ff))
        return ff.gate * y[0] * ca.cross(ff.e3, ff.e1)

    def accel_ca(self, ff: FlowFrameCa, mass_kg: float):
        """Residual acceleration [m/s^2], casadi 3-vector, world frame."""
        return self.force_ca(ff) / mass_kg

    def pair_accel_ca(self, p_low, v_low, p_top, q_top, dw: DownwashParams, mass_kg: float):
        """Residual acceleration of one pair; q_top the source's quaternion (xyzw)."""
        return self.accel_ca(flow_frame_ca(p_low, v_low, p_top, q_top, dw), mass_kg)

    def casadi_function(self, dw: DownwashParams, mass_kg: float) -> ca.Function:
        """``knode_dw_accel(p_low, v_low, p_top, q_top) -> a`` [m/s^2]; callable on SX or MX."""
        syms = [ca.SX.sym(n, k) for n, k in (("p_low", 3), ("v_low", 3), ("p_top", 3))]
        q_top = ca.SX.sym("q_top", 4)
        out = self.pair_accel_ca(*syms, q_top, dw, mass_kg)
        return ca.Function(
            "knode_dw_accel", [*syms, q_top], [out], ["p_low", "v_low", "p_top", "q_top"], ["a"]
        )

    # construction

    def with_metadata(self, metadata: dict[str, Any]) -> KnodeResidual:
        return KnodeResidual(self.arch, self.input_mean, self.input_std, self.branches, metadata)

    def arrays(self) -> dict[str, np.ndarray]:
        """The npz content: ``<branch>.w<l>``, ``<branch>.b<l>``, ``<branch>.output_scale``."""
        out = {}
        for br in self.branches:
            for i, (w, b) in enumerate(zip(br.weights, br.biases, strict=True)):
                out[f"{br.spec.name}.w{i}"] = np.asarray(w)
                out[f"{br.spec.name}.b{i}"] = np.asarray(b)
            out[f"{br.spec.name}.output_scale"] = np.asarray(br.output_scale)
        return out


def from_arrays(
    arch: KnodeArchitecture,
    arrays: dict[str, np.ndarray],
    input_mean,
    input_std,
    metadata: dict[str, Any] | None = None,
    file: str | Path = "<arrays>",
) -> KnodeResidual:
    """Build a residual from the npz arrays, checking every name, shape and value."""
    expected = set()
    branches = []
    for spec in arch.branches:
        ws, bs = [], []
        for i, (n_out, n_in) in enumerate(spec.layer_shapes()):
            ws.append(_array(arrays, f"{spec.name}.w{i}", (n_out, n_in), expected, file))
            bs.append(_array(arrays, f"{spec.name}.b{i}", (n_out,), expected, file))
        scale = _array(arrays, f"{spec.name}.output_scale", (spec.n_out,), expected, file)
        branches.append(BranchWeights(spec, tuple(ws), tuple(bs), scale))
    extra = set(arrays) - expected
    if extra:
        raise KnodeModelError(
            file, f"unexpected arrays {sorted(extra)} for architecture {arch.name!r}"
        )
    mean = _checked(input_mean, "input_mean", file)
    std = _checked(input_std, "input_std", file)
    if mean.shape != (3,) or std.shape != (3,) or np.any(std <= 0.0):
        raise KnodeModelError(file, "input normalisation needs 3 means and 3 positive stds")
    return KnodeResidual(arch, mean, std, tuple(branches), dict(metadata or {}))


def _array(arrays, key: str, shape: tuple[int, ...], expected: set, file) -> np.ndarray:
    expected.add(key)
    if key not in arrays:
        raise KnodeModelError(file, f"array {key!r} missing")
    a = np.asarray(arrays[key])
    if a.shape != shape:
        raise KnodeModelError(file, f"array {key!r} has shape {a.shape}, needs {shape}")
    return _checked(a, key, file)


def _checked(a, key: str, file: str | Path) -> np.ndarray:
    a = np.asarray(a)
    if not np.issubdtype(a.dtype, np.floating):
        raise KnodeModelError(file, f"{key}: dtype {a.dtype} is not floating point")
    if not np.all(np.isfinite(a)):
        raise KnodeModelError(file, f"{key}: contains NaN or infinity")
    return _frozen(a)


def init_residual(
    arch: KnodeArchitecture,
    seed: int,
    input_mean=(0.3, 0.05, 0.0),
    input_std=(0.1, 0.05, 0.2),
    output_scale: dict[str, float] | None = None,
) -> KnodeResidual:
    """Seeded initial weights: Glorot-uniform hidden layers, a zero output layer (so a new
    residual adds nothing and KNODE-DW starts equal to DW)."""
    rng = np.random.default_rng(seed)
    scale = {**DEFAULT_OUTPUT_SCALE, **(output_scale or {})}
    arrays = {}
    for spec in arch.branches:
        shapes = spec.layer_shapes()
        for i, (n_out, n_in) in enumerate(shapes):
            last = i == len(shapes) - 1
            bound = math.sqrt(6.0 / (n_in + n_out))
            arrays[f"{spec.name}.w{i}"] = (
                np.zeros((n_out, n_in)) if last else rng.uniform(-bound, bound, (n_out, n_in))
            )
            arrays[f"{spec.name}.b{i}"] = np.zeros(n_out)
        arrays[f"{spec.name}.output_scale"] = np.full(spec.n_out, scale[spec.name])
    return from_arrays(arch, arrays, input_mean, input_std)
