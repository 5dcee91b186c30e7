"""Benchmark of the separation constraints in the OCP: solve times with the constraint on and
binding against the same controller without it, for 0, 1, 2 and 4 neighbours.

    python -m tools.bench_separation [--seconds 6] [--neighbours 0 1 2 4] [--json]

One vehicle on the L1 KNODE-DW controller (N = 20, compiled code, 200 Hz) flies the nominal
model (numpy, no plant) along x at 0.5 m/s on a reference through the place of a neighbour
hovering on its path, (0, 0, 1); further neighbours hover 0.25 m above that place, 0.42 m
to the side and 0.3 m below and to the other side. With radii xy 0.12 m, z 0.2 m
(``RADII``) the plan goes round the neighbour on the path. Every neighbour is in the model
(max_neighbours = the count) and in the constraints (SeparationSettings.neighbours = the
count). A tick is **binding** when a separation row of its plan is active (its clamp entry
set: groundstation/control/kkt.py). With 0 neighbours the OCP has no separation rows: "on"
is then the unconstrained problem, a check of the harness.

Reported per neighbour count, with the constraint off and on: solve median, p99 and max of
all ticks, and of the binding ticks; the QP paths taken (groundstation/control/mpc.py); the
closest approach to the neighbour on the path in ellipsoid radii (>= 1: outside); and the
binding median over the median without the constraint, against ``TARGET`` (issue 13). The
stopwatch is the thread's CPU clock (immune to other load on the machine); --json prints the
whole result as one JSON object on the last line.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

import numpy as np

from groundstation.control.controller import VehicleController
from groundstation.control.settings import ControllerSettings, SeparationSettings
from models import params
from models.integrators import rk4
from models.nominal import f_nom_np
from models.state import QUAT

TARGET = 1.3  # median solve of the binding ticks over the median without the constraint
RADII = dict(xy_m=0.12, z_m=0.2)
RATE_HZ = 200.0
MASS_KG = 0.034
VARIANT = "l1_knode_dw_mpc"
PLACES = [(0.0, 0.0, 1.0), (0.0, 0.0, 1.25), (0.3, 0.3, 1.0), (0.0, -0.3, 0.7)]


def neighbours(count: int) -> list[np.ndarray]:
    """The neighbour on the path and count - 1 others around it, hovering (10 each)."""
    return [np.r_[p, 0, 0, 0, 0, 0, 0, 1.0] for p in PLACES[:count]]


def fly(count: int, on: bool, seconds: float, residual) -> dict:
    """One flight past the neighbours; solve times, QP paths and the closest approach."""
    sep = SeparationSettings(**RADII, neighbours=max(count, 1)) if on else SeparationSettings()
    settings = ControllerSettings(variant=VARIANT, max_neighbours=count, separation=sep)
    ctrl = VehicleController("bench", settings, MASS_KG, 1.0 / RATE_HZ, residual=residual)
    ctrl.mpc.clock = time.thread_time
    g = params.environment().gravity_m_s2
    others, n_rows = neighbours(count), ctrl.builder.separation.n_rows
    n, dt = settings.horizon_steps, 1.0 / RATE_HZ
    x = np.r_[-1.0, 0.02, 1.0, 0, 0, 0, 0, 0, 0, 1.0]
    state, solve, binding, paths, closest = ctrl.initial_state(), [], [], Counter(), np.inf
    for k in range(int(seconds * RATE_HZ)):
        t = k * dt
        ahead = t + settings.step_s * np.arange(n + 1)
        px = np.clip(-1.0 + 0.5 * ahead, -1.0, 1.0)
        ref = np.c_[px, 0 * ahead, 1 + 0 * ahead, np.where(px < 1.0, 0.5, 0.0), 0 * px, 0 * px]
        state, out = ctrl.step(state, x, others, t, ref, deadline_ms=np.inf)
        solve.append(out.solve_ms)
        paths[out.qp_path] += 1
        rows = out.plan.clamp[-n_rows:] if n_rows and out.plan is not None else np.zeros(0)
        binding.append(bool(np.any(rows > 0.5)))
        x = rk4(lambda xx, uu: f_nom_np(xx, uu, MASS_KG, g), x, out.u, dt)
        x[QUAT] /= np.linalg.norm(x[QUAT])
        if others:
            d = x[:3] - others[0][:3]
            scaled = np.r_[d[:2] / RADII["xy_m"], d[2] / RADII["z_m"]]
            closest = min(closest, float(np.linalg.norm(scaled)))
    solve_ms, bind = np.array(solve), np.array(binding)
    return {
        "all": _stats(solve_ms),
        "binding": _stats(solve_ms[bind]),
        "binding_fraction": float(bind.mean()),
        "qp_paths": dict(paths),
        "closest_ellipsoid": closest if others else None,
    }


def _stats(ms: np.ndarray) -> dict:
    if ms.size == 0:
        return {"median_ms": None, "p99_ms": None, "max_ms": None, "n": 0}
    return {
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(np.max(ms)),
        "n": int(ms.size),
    }


def separation_cases(counts, seconds: float, residual) -> dict:
    out = {}
    for count in counts:
        off = fly(count, False, seconds, residual)
        on = fly(count, True, seconds, residual)
        base = off["all"]["median_ms"]
        bind = on["binding"]["median_ms"]
        out[str(count)] = {
            "off": off,
            "on": on,
            "median_on_over_off": on["all"]["median_ms"] / base,
            "binding_median_over_off": None if bind is None else bind / base,
        }
    return out


def _ms(v) -> str:
    return f"{v:8.3f}" if v is not None else f"{'-':>8}"


def print_cases(cases: dict) -> None:
    print(f"separation constraints ({VARIANT}, N = 20, {RATE_HZ:.0f} Hz; ms of thread CPU time)")
    head = f"{'neighbours':>10} {'case':<14} {'median':>8} {'p99':>8} {'max':>8} {'ticks':>6}"
    print(head + "  qp paths")
    for count, case in cases.items():
        for label, run, s in (
            ("off", case["off"], case["off"]["all"]),
            ("on", case["on"], case["on"]["all"]),
            ("on, binding", None, case["on"]["binding"]),
        ):
            paths = " ".join(f"{k} {v}" for k, v in sorted(run["qp_paths"].items())) if run else ""
            print(
                f"{count:>10} {label:<14} {_ms(s['median_ms'])} {_ms(s['p99_ms'])} "
                f"{_ms(s['max_ms'])} {s['n']:6d}  {paths}"
            )
        ratio = case["binding_median_over_off"]
        close_on, close_off = case["on"]["closest_ellipsoid"], case["off"]["closest_ellipsoid"]
        if close_on is not None:
            print(
                f"{'':>10} binding median / off median {ratio:.2f} (target <= {TARGET}); "
                f"binding {case['on']['binding_fraction']:.0%} of ticks; closest approach "
                f"{close_on:.2f} on, {close_off:.2f} off (ellipsoid radii)"
            )


def main() -> None:
    from tools.bench_mpc import residual

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0, help="flight length per case, s")
    parser.add_argument("--neighbours", type=int, nargs="+", default=[0, 1, 2, 4])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if any(not 0 <= c <= len(PLACES) for c in args.neighbours):
        parser.error(f"--neighbours: each from 0 to {len(PLACES)}")
    model, note = residual()
    print(f"KNODE-DW residual: {note}")
    cases = separation_cases(args.neighbours, args.seconds, model)
    print_cases(cases)
    if args.json:
        print(json.dumps({"separation": cases, "target_median_ratio": TARGET, "radii_m": RADII}))


if __name__ == "__main__":
    main()
