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
(elsewhere the models coincide), with the vehicle above the trainer's minimum altitude.
Prints a table; with ``--json`` the last line is one JSON object of the figures.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from models.downwash import flow_frame_np
from models.flightlog import read_flight_log
from models.knode import KnodeResidual, default_model_path, load_knode, trained_downwash
from models.rotation import rotation_np
from tools.knode.dataset import (
    MIN_ALTITUDE_M,
    ActuatorModel,
    choose_source,
    flight_samples,
    resample_flight,
    sample_period,
)
from tools.knode.prediction import KINDS, actuator_for, step


def one_step_errors(
    log, residual: KnodeResidual | None, source=None, actuator: ActuatorModel | None = None
) -> dict[str, np.ndarray]:
    """(n, 3) velocity-derivative errors per model at the log's own sample period."""
    v = next(v for v in log.vehicles() if log.sources(v))
    dt = sample_period(log, v, choose_source(log, v, source))
    s = flight_samples(log, dt, source, actuator=actuator or actuator_for(residual),
                       dw=trained_downwash(residual))  # fmt: skip
    if s is None:
        return {}
    out = {}
    for kind in KINDS:
        x1, _ = step(kind, residual, s.x0[:, :10], s.u, s.top_p, s.top_v, s.top_q, s.top_mask,
                     s.mass, s.dt)  # fmt: skip
        out[kind] = (x1[:, 3:6] - s.x1[:, 3:6]) / s.dt[:, None]
    return out


def horizon_errors(
    log, residual, steps=20, step_s=0.05, source=None, actuator: ActuatorModel | None = None
) -> dict[str, dict]:
    """Roll-outs over the horizon from each grid point inside the downwash.

    Per model: ``vdot`` (steps, n, 3) per-step velocity-derivative errors, ``v_end`` and
    ``p_end`` (n, 3) errors at the horizon's end; n windows.
    """
    tracks = resample_flight(log, step_s, source, actuator=actuator or actuator_for(residual))
    dw = trained_downwash(residual)
    out = {k: {"vdot": [], "v_end": [], "p_end": []} for k in KINDS}
    for name, tr in tracks.items():
        others = [o for o in tracks if o != name]
        n = tr.t.size - steps
        if not others or n <= 0:
            continue
        windows = np.array([tr.valid[i : i + steps].all() for i in range(n)])
        top = np.stack([tracks[o].x for o in others], axis=1)
        top_ok = np.stack([tracks[o].state_valid for o in others], axis=1).astype(float)
        ff = flow_frame_np(tr.x[:n, None, 0:3], tr.x[:n, None, 3:6], top[:n, :, 0:3],
                           rotation_np(top[:n, :, 6:10]), dw)  # fmt: skip
        inside = (np.sum(ff.gate * top_ok[:n], axis=1) > 1e-6) & (tr.x[:n, 2] >= MIN_ALTITUDE_M)
        start = np.flatnonzero(windows & inside)
        if start.size == 0:
            continue
        mass = np.full(start.size, tr.mass_kg)
        dt = np.full(start.size, step_s)
        sources = (top[start, :, 3:6], top[start, :, 6:10], top_ok[start], mass, dt)
        for kind in KINDS:
            x, tp = tr.x[start, :10], top[start, :, 0:3]
            errors = []
            for j in range(steps):
                prev_v = x[:, 3:6]
                x, tp = step(kind, residual, x, tr.u[start + j], tp, *sources)
                true_vdot = (tr.x[start + j + 1, 3:6] - tr.x[start + j, 3:6]) / step_s
                errors.append((x[:, 3:6] - prev_v) / step_s - true_vdot)
            out[kind]["vdot"].append(np.stack(errors))
            out[kind]["v_end"].append(x[:, 3:6] - tr.x[start + steps, 3:6])
            out[kind]["p_end"].append(x[:, 0:3] - tr.x[start + steps, 0:3])
    empty = {"vdot": np.zeros((steps, 0, 3)), "v_end": np.zeros((0, 3)), "p_end": np.zeros((0, 3))}
    return {
        k: {m: np.concatenate(v, axis=-2) if v else empty[m] for m, v in d.items()}
        for k, d in out.items()
    }


def _rmse(e: np.ndarray) -> float:
    """RMS of the error vector's norm over all leading axes."""
    return float(np.sqrt(np.mean(np.sum(e * e, axis=-1)))) if e.size else float("nan")


def _figures(one: np.ndarray, hor: dict, steps: int) -> dict[str, float]:
    at = sorted({1, min(5, steps), min(10, steps), steps})
    figures = {
        "one_step_vdot_rmse": _rmse(one),
        "one_step_vdot_z_rmse": _rmse(one[:, 2:3]),
        "one_step_vdot_z_bias": float(np.mean(one[:, 2])) if one.size else float("nan"),
        "horizon_vdot_rmse": _rmse(hor["vdot"]),
        "horizon_v_end_rmse": _rmse(hor["v_end"]),
        "horizon_p_end_rmse": _rmse(hor["p_end"]),
        "samples": int(one.shape[0]),
        "windows": int(hor["v_end"].shape[0]),
    }
    for j in at:
        figures[f"horizon_vdot_rmse_step{j}"] = _rmse(hor["vdot"][j - 1])
    return figures


def evaluate(
    dirs, residual, steps=20, step_s=0.05, source=None, actuator: ActuatorModel | None = None
) -> dict[str, dict]:
    """Figures per flight directory and pooled ("all"): RMSE [m/s^2, m/s, m] per model."""
    results = {}
    pooled = {k: {"one": [], "vdot": [], "v_end": [], "p_end": []} for k in KINDS}
    for d in dirs:
        log = read_flight_log(d)
        one = one_step_errors(log, residual, source, actuator)
        hor = horizon_errors(log, residual, steps, step_s, source, actuator)
        row = {}
        for k in KINDS:
            e1 = one.get(k, np.zeros((0, 3)))
            pooled[k]["one"].append(e1)
            for m in ("vdot", "v_end", "p_end"):
                pooled[k][m].append(hor[k][m])
            row[k] = _figures(e1, hor[k], steps)
        results[Path(d).name] = row
    results["all"] = {
        k: _figures(
            np.concatenate(p["one"]),
            {m: np.concatenate(p[m], axis=-2) for m in ("vdot", "v_end", "p_end")},
            steps,
        )
        for k, p in pooled.items()
    }
    return results


def print_table(results: dict, steps: int) -> None:
    cols = ("one_step_vdot_rmse", "one_step_vdot_z_bias", "horizon_vdot_rmse_step1",
            f"horizon_vdot_rmse_step{min(5, steps)}", f"horizon_vdot_rmse_step{steps}",
            "horizon_vdot_rmse", "horizon_p_end_rmse")  # fmt: skip
    heads = ("1-step", "1-step z bias", "H step 1", f"H step {min(5, steps)}",
             f"H step {steps}", "H all", "H p_end m")  # fmt: skip
    print("velocity-derivative errors [m/s^2] (RMS of the error norm); H: horizon roll-outs")
    print(f"{'flight':<22}{'model':<10}" + "".join(f"{h:>14}" for h in heads))
    for flight, row in results.items():
        for k in KINDS:
            vals = "".join(f"{row[k][c]:>14.3f}" for c in cols)
            print(f"{flight:<22}{k:<10}{vals}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="KNODE-DW prediction errors on flight logs")
    p.add_argument("--logs", nargs="+", type=Path, required=True)
    p.add_argument("--model", type=Path, default=default_model_path())
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--step-s", type=float, default=0.05)
    p.add_argument("--source", default=None)
    p.add_argument("--motor-tau", type=float, default=None, help="motor lag [s] of the inputs")
    p.add_argument("--latency", type=float, default=None, help="command latency [s]")
    p.add_argument("--figure", type=Path, default=None, help="PNG of the fit along a flight")
    p.add_argument("--figure-log", type=Path, default=None, help="flight for the figure")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    residual = load_knode(args.model)
    actuator = actuator_for(residual)
    if args.motor_tau is not None or args.latency is not None:
        actuator = ActuatorModel(
            actuator.latency_s if args.latency is None else args.latency,
            actuator.motor_time_constant_s if args.motor_tau is None else args.motor_tau,
        )
    results = evaluate(args.logs, residual, args.steps, args.step_s, args.source, actuator)
    print_table(results, args.steps)
    if args.figure is not None:
        from tools.knode.plots import plot_fit

        plot_fit(args.figure_log or args.logs[0], residual, args.figure, args.source, actuator)
        print(f"wrote {args.figure}")
    if args.json:
        print(json.dumps({"model": str(args.model), "results": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
