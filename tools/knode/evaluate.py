"""Prediction error of the nominal, DW and KNODE-DW models on flight logs (numpy flight forms).

    python -m tools.knode.evaluate --logs DIR [DIR ...] [--model models/trained/knode_dw_hw.npz]
        [--figure docs/figures/knode_fit.png --figure-log DIR] [--json]

- one-step: x_k+1 = RK4(f_nom + sum_m [DW_m + residual_m] / mass) at the log's sample period,
  error of the mean velocity derivative (v_k+1 - v_k)/dt against the logged one [m/s^2];
- multi-step: open-loop roll-outs over the MPC horizon (``--steps`` x ``--step-s``, default
  20 x 0.05 s) from every grid point inside the downwash, the logged commands averaged over
  each step, the sources propagated at constant velocity as in the MPC; RMSE of the per-step
  velocity derivative and the velocity / position error at the horizon's end.

``truth_dw`` is a reference, not a candidate: the DW model with the simulator's truth
constants (the floor a perfect DW model reaches in these tests on a simulated flight; on a
hardware flight it means nothing). Only samples where a source's pair gate is open enter
(elsewhere the models coincide).
Prints a table; with ``--json`` the last line is one JSON object of the figures.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from models import params
from models.downwash import flow_frame_np, pair_force_np
from models.flightlog import read_flight_log
from models.integrators import rk4
from models.knode import KnodeResidual, default_model_path, load_knode
from models.nominal import f_nom_np
from models.rotation import rotation_np
from tools.knode.dataset import choose_source, flight_samples, resample_flight, sample_period

KINDS = ("nominal", "dw", "knode_dw", "truth_dw")


def interaction_accel(kind, residual, x, top_p, top_v, top_q, mask, mass):
    """Modelled interaction acceleration (n, 3) [m/s^2] on the lower vehicle, world frame."""
    if kind == "nominal":
        return np.zeros(x.shape[:-1] + (3,))
    dw = params.downwash("truth" if kind == "truth_dw" else "controller")
    rot = rotation_np(top_q)
    p, v = x[..., None, 0:3], x[..., None, 3:6]
    force = pair_force_np(p, v, top_p, rot, dw)
    if kind == "knode_dw":
        force = force + residual.force_np(flow_frame_np(p, v, top_p, rot, dw))
    return np.sum(force * mask[..., None], axis=-2) / np.asarray(mass)[..., None]


def step(kind, residual, x, u, top_p, top_v, top_q, mask, mass, dt):
    """One RK4 step of (x (n, 10), sources at constant velocity) -> x, top_p."""
    g = params.environment().gravity_m_s2
    n, k = x.shape[0], top_p.shape[1]

    def f(aug, uu):
        xx, tp = aug[:, :10], aug[:, 10:].reshape(n, k, 3)
        a = interaction_accel(kind, residual, xx, tp, top_v, top_q, mask, mass)
        return np.concatenate([f_nom_np(xx, uu, mass, g, a), top_v.reshape(n, 3 * k)], axis=1)

    aug = rk4(f, np.concatenate([x, top_p.reshape(n, 3 * k)], axis=1), u, np.asarray(dt)[:, None])
    return aug[:, :10], aug[:, 10:].reshape(n, k, 3)


def one_step_errors(log, residual: KnodeResidual | None, source=None) -> dict[str, np.ndarray]:
    """(n, 3) velocity-derivative errors per model at the log's own sample period."""
    v = next(v for v in log.vehicles() if log.sources(v))
    dt = sample_period(log, v, choose_source(log, v, source))
    s = flight_samples(log, dt, source)
    if s is None:
        return {}
    out = {}
    for kind in KINDS:
        x1, _ = step(kind, residual, s.x0[:, :10], s.u, s.top_p, s.top_v, s.top_q, s.top_mask,
                     s.mass, s.dt)  # fmt: skip
        out[kind] = (x1[:, 3:6] - s.x1[:, 3:6]) / s.dt[:, None]
    return out


def horizon_errors(log, residual, steps=20, step_s=0.05, source=None) -> dict[str, dict]:
    """Roll-outs over the horizon from each grid point inside the downwash."""
    tracks = resample_flight(log, step_s, source)
    dw = params.downwash("controller")
    out = {k: {"vdot": [], "v_end": [], "p_end": []} for k in KINDS}
    for name, tr in tracks.items():
        others = [o for o in tracks if o != name]
        if not others:
            continue
        n = tr.t.size - steps
        if n <= 0:
            continue
        windows = np.array([tr.valid[i : i + steps].all() for i in range(n)])
        top = np.stack([tracks[o].x for o in others], axis=1)
        top_ok = np.stack([tracks[o].state_valid for o in others], axis=1).astype(float)
        ff = flow_frame_np(tr.x[:n, None, 0:3], tr.x[:n, None, 3:6], top[:n, :, 0:3],
                           rotation_np(top[:n, :, 6:10]), dw)  # fmt: skip
        start = np.flatnonzero(windows & (np.sum(ff.gate * top_ok[:n], axis=1) > 1e-6))
        if start.size == 0:
            continue
        mass = np.full(start.size, tr.mass_kg)
        dt = np.full(start.size, step_s)
        for kind in KINDS:
            x = tr.x[start, :10]
            tp = top[start, :, 0:3]
            prev_v = x[:, 3:6]
            for j in range(steps):
                x, tp = step(kind, residual, x, tr.u[start + j], tp, top[start, :, 3:6],
                             top[start, :, 6:10], top_ok[start], mass, dt)  # fmt: skip
                true_vdot = (tr.x[start + j + 1, 3:6] - tr.x[start + j, 3:6]) / step_s
                out[kind]["vdot"].append((x[:, 3:6] - prev_v) / step_s - true_vdot)
                prev_v = x[:, 3:6]
            out[kind]["v_end"].append(x[:, 3:6] - tr.x[start + steps, 3:6])
            out[kind]["p_end"].append(x[:, 0:3] - tr.x[start + steps, 0:3])
    return {k: {m: np.concatenate(v) if v else np.zeros((0, 3)) for m, v in d.items()}
            for k, d in out.items()}  # fmt: skip


def _rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e * e, axis=-1)))) if e.size else float("nan")


def _rmse_z(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e[:, 2] ** 2))) if e.size else float("nan")


def evaluate(dirs, residual, steps=20, step_s=0.05, source=None) -> dict[str, dict]:
    """Figures per flight directory and pooled: RMSE [m/s^2, m/s, m] per model."""
    results = {}
    pooled = {k: {"one": [], "vdot": [], "v_end": [], "p_end": []} for k in KINDS}
    for d in dirs:
        log = read_flight_log(d)
        one = one_step_errors(log, residual, source)
        hor = horizon_errors(log, residual, steps, step_s, source)
        row = {}
        for k in KINDS:
            e1 = one.get(k, np.zeros((0, 3)))
            pooled[k]["one"].append(e1)
            for m in ("vdot", "v_end", "p_end"):
                pooled[k][m].append(hor[k][m])
            row[k] = {
                "one_step_vdot_rmse": _rmse(e1),
                "one_step_vdot_z_rmse": _rmse_z(e1),
                "horizon_vdot_rmse": _rmse(hor[k]["vdot"]),
                "horizon_v_end_rmse": _rmse(hor[k]["v_end"]),
                "horizon_p_end_rmse": _rmse(hor[k]["p_end"]),
                "samples": int(e1.shape[0]),
                "windows": int(hor[k]["v_end"].shape[0]),
            }
        results[Path(d).name] = row
    results["all"] = {
        k: {
            "one_step_vdot_rmse": _rmse(np.concatenate(p["one"])),
            "one_step_vdot_z_rmse": _rmse_z(np.concatenate(p["one"])),
            "horizon_vdot_rmse": _rmse(np.concatenate(p["vdot"])),
            "horizon_v_end_rmse": _rmse(np.concatenate(p["v_end"])),
            "horizon_p_end_rmse": _rmse(np.concatenate(p["p_end"])),
        }
        for k, p in pooled.items()
    }
    return results


def print_table(results: dict) -> None:
    cols = ("one_step_vdot_rmse", "horizon_vdot_rmse", "horizon_v_end_rmse", "horizon_p_end_rmse")
    heads = ("1-step vdot m/s2", "H vdot m/s2", "H v_end m/s", "H p_end m")
    print(f"{'flight':<24}{'model':<10}" + "".join(f"{h:>18}" for h in heads))
    for flight, row in results.items():
        for k in KINDS:
            vals = "".join(f"{row[k][c]:>18.4f}" for c in cols)
            print(f"{flight:<24}{k:<10}{vals}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="KNODE-DW prediction errors on flight logs")
    p.add_argument("--logs", nargs="+", type=Path, required=True)
    p.add_argument("--model", type=Path, default=default_model_path())
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--step-s", type=float, default=0.05)
    p.add_argument("--source", default=None)
    p.add_argument("--figure", type=Path, default=None, help="PNG of the fit along a flight")
    p.add_argument("--figure-log", type=Path, default=None, help="flight for the figure")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    residual = load_knode(args.model)
    results = evaluate(args.logs, residual, args.steps, args.step_s, args.source)
    print_table(results)
    if args.figure is not None:
        from tools.knode.plots import plot_fit

        plot_fit(args.figure_log or args.logs[0], residual, args.figure, args.source)
        print(f"wrote {args.figure}")
    if args.json:
        print(json.dumps({"model": str(args.model), "results": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
