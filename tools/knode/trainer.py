"""Train the KNODE-DW residual on flight logs: one-step RK4 loss, Adam, early stopping.

Reproducible: float64, seeded initial weights (numpy) and batch order (torch generator),
deterministic torch algorithms. Train/validation split by flight, never by sample.
"""

from __future__ import annotations

import dataclasses
import hashlib
import platform
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.downwash import flow_frame_np
from models.knode import (
    MODEL_VERSION,
    KnodeResidual,
    architecture,
    constants_record,
    init_residual,
)
from models.params import DownwashParams
from models.rotation import rotation_np
from models.state import NX, NX_PLANT, RATES

from .dataset import Samples, load_samples
from .one_step import Batch, OneStepModel, row_weights, velocity_derivative_error, weighted_loss
from .settings import TrainSettings, actuator_of, downwash_of
from .torch_model import KnodeTorch

# Floors of the input std [m, m, m/s]. The training flights barely excite v_z^F (both
# scenarios fly level), so without a wide floor the network could key on velocity noise and
# extrapolate wildly when the MPC predicts a climb or a sink.
_STD_FLOOR = (0.05, 0.05, 0.5)


def split_by_flight(dirs: list[Path], fraction: float, seed: int) -> tuple[list, list]:
    """Seeded choice of validation flights (at least one, at least one left to train)."""
    if len(dirs) < 2:
        raise ValueError("a train/validation split by flight needs at least two flights")
    order = np.random.default_rng(seed).permutation(len(dirs))
    n_val = min(len(dirs) - 1, max(1, round(fraction * len(dirs))))
    val = sorted(dirs[i] for i in order[:n_val])
    return sorted(d for d in dirs if d not in val), val


def input_statistics(s: Samples, dw: DownwashParams) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of [z, r, v_axial] over the (sample, source) pairs inside the gate."""
    ff = flow_frame_np(s.x0[:, None, 0:3], s.x0[:, None, 3:6], s.top_p, rotation_np(s.top_q), dw)
    inside = (ff.gate * s.top_mask) > 0.5
    if not np.any(inside):
        inside = (ff.gate * s.top_mask) > 0.0
    x = np.stack([ff.z[inside], ff.r[inside], ff.v_axial[inside]], axis=-1)
    return x.mean(axis=0), np.maximum(x.std(axis=0), _STD_FLOOR)


def _flight_bias(s: Samples, flight: str) -> float:
    """The thrust bias removed from one flight's samples [m/s^2] (0 when none was)."""
    mine = s.flight == flight
    return float(np.mean(s.thrust_bias_n[mine] / s.mass[mine])) if np.any(mine) else 0.0


def _file_digest(directory: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(directory.glob("*")):
        if p.is_file():
            h.update(p.name.encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _evaluate(model: OneStepModel, b: Batch, weights: torch.Tensor) -> dict[str, float]:
    with torch.no_grad():
        pred = model.step(b)
        err = velocity_derivative_error(pred, b)
        out = {
            "loss": float(weighted_loss(pred, b, weights)),
            "vdot_rmse_m_s2": float(torch.sqrt(torch.mean(torch.sum(err * err, dim=1)))),
            "vdot_z_rmse_m_s2": float(torch.sqrt(torch.mean(err[:, 2] ** 2))),
        }
        if pred.shape[1] == NX_PLANT:
            werr = (pred[:, RATES] - b.x1[:, RATES]) / b.dt[:, None]
            out["wdot_rmse_rad_s2"] = float(torch.sqrt(torch.mean(torch.sum(werr * werr, dim=1))))
        return out


def train(
    train_dirs: list[str | Path],
    val_dirs: list[str | Path] | None,
    settings: TrainSettings,
    progress: bool = True,
) -> tuple[KnodeResidual, dict[str, Any]]:
    """Train a residual; returns it (with its metadata) and the metadata alone."""
    train_dirs = [Path(d) for d in train_dirs]
    if val_dirs:
        val_dirs = [Path(d) for d in val_dirs]
    else:
        train_dirs, val_dirs = split_by_flight(train_dirs, settings.val_fraction, settings.seed)
    dt = settings.sample_period_s or None
    source = settings.source or None
    actuator = actuator_of(settings)
    dw = downwash_of(settings)
    floor = settings.min_altitude_m
    unbiased = settings.remove_thrust_bias
    train_s, train_periods = load_samples(train_dirs, dt, source, floor, actuator, dw, unbiased)
    val_s, val_periods = load_samples(val_dirs, dt, source, floor, actuator, dw, unbiased)

    arch = architecture(settings.arch, settings.hidden or None)
    nx = NX_PLANT if arch.branch("torque") is not None else NX
    if nx == NX_PLANT and not (train_s.has_rates.all() and val_s.has_rates.all()):
        raise ValueError(
            "the torque branch needs 13-state data (logged body rates, e.g. plant states); "
            "these logs have none: train the hardware (forces only) architecture"
        )
    torch.manual_seed(settings.seed)
    torch.use_deterministic_algorithms(True)
    mean, std = input_statistics(train_s, dw)
    net = KnodeTorch(init_residual(arch, settings.seed, mean, std))
    kw = {"rate_time_constant_s": settings.rate_time_constant_s, "dw": dw}
    model = OneStepModel.build("knode_dw", net, nx, **kw)
    weights = row_weights(nx, **dataclasses.asdict(settings.loss))
    tb, vb = Batch.of(train_s), Batch.of(val_s)
    baselines = {
        split: {k: _evaluate(OneStepModel.build(k, None, nx, **kw), b, weights)
                for k in ("nominal", "dw")}
        for split, b in (("train", tb), ("validation", vb))
    }  # fmt: skip

    opt = torch.optim.Adam(net.parameters(), lr=settings.learning_rate)
    gen = torch.Generator().manual_seed(settings.seed)
    best = (float("inf"), -1, {k: v.clone() for k, v in net.state_dict().items()})
    history = []
    bar = tqdm(range(settings.epochs), desc="KNODE-DW", unit="epoch", disable=not progress)
    for epoch in bar:
        perm = torch.randperm(len(train_s), generator=gen)
        total = 0.0
        for start in range(0, len(train_s), settings.batch_size):
            b = tb.rows(perm[start : start + settings.batch_size])
            loss = weighted_loss(model.step(b), b, weights)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(b.dt)
        val_loss = _evaluate(model, vb, weights)["loss"]
        history.append((total / len(train_s), val_loss))
        bar.set_postfix(train=f"{history[-1][0]:.4g}", val=f"{val_loss:.4g}")
        if val_loss < best[0] * (1.0 - settings.min_improvement):
            best = (val_loss, epoch, {k: v.clone() for k, v in net.state_dict().items()})
        elif epoch - best[1] >= settings.patience_epochs:
            break
    bar.close()
    net.load_state_dict(best[2])

    metrics = {
        "epochs_run": len(history),
        "best_epoch": best[1] + 1,
        "samples": {"train": len(train_s), "validation": len(val_s)},
        "one_step": {
            split: {**baselines[split], "knode_dw": _evaluate(model, b, weights)}
            for split, b in (("train", tb), ("validation", vb))
        },
        "history_every_10": [list(h) for h in history[::10]],
    }
    data = [
        {
            "directory": str(d),
            "split": split,
            "sample_period_s": periods[str(d)],
            "samples": int(np.sum(s.flight == d.name)),
            "sha256_16": _file_digest(d),
            "thrust_bias_m_s2": _flight_bias(s, d.name),
        }
        for split, dirs, periods, s in (
            ("train", train_dirs, train_periods, train_s),
            ("validation", val_dirs, val_periods, val_s),
        )
        for d in dirs
    ]
    meta = {
        "model_definition_version": MODEL_VERSION,
        "seed": settings.seed,
        "training": {
            **dataclasses.asdict(settings),
            "state_rows": nx,
            "actuator": dataclasses.asdict(actuator),
            "optimizer": "Adam",
            "loss": {
                **dataclasses.asdict(settings.loss),
                "form": "weighted MSE of (x_pred - x)/dt",
            },
            "dw_constants": constants_record(dw, settings.downwash_file),
            "integrator": "rk4, one step of the sample period",
            "torch": torch.__version__,
            "python": platform.python_version(),
        },
        "metrics": metrics,
        "data": data,
    }
    return net.to_residual(meta), meta
