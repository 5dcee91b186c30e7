"""Benchmark of the controllers: solve times per variant, a step response, and real-time
late ticks of three vehicles at 400/400/200 Hz in separate processes.

    python -m tools.bench_mpc [--seconds 60] [--json]

1. Solve time per variant (median, p99, max) at N = 20 over a closed-loop flight of the
   two-vehicle stack (config/two_stack.toml, both vehicles on the variant), compiled code.
2. Tracking sanity: hover, then a 1 m step in x and in z, nominal MPC on the mock plant
   with its disturbances switched off; time until the error stays under 5 cm.
3. Real time: three processes, each running one L1 KNODE-DW controller on an
   absolute-deadline loop at 400, 400 and 200 Hz for --seconds, on live synthetic states
   (a vehicle under a neighbour, moving); a tick is late when its solve ends after the next
   tick's start.

KNODE-DW variants use the shipped model when there is one, else a fixed random network of
the hardware architecture (said in the output).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import platform
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from groundstation.config import load_config
from groundstation.control.controller import VehicleController
from groundstation.control.settings import VARIANTS, ControllerSettings
from groundstation.processes.common import set_realtime
from groundstation.sim import simulate
from models import knode

ROOT = Path(__file__).resolve().parent.parent


def residual() -> tuple[knode.KnodeResidual, str]:
    path = knode.default_model_path()
    if path.with_suffix(".npz").exists():
        return knode.load_knode(path), f"shipped model {path.name}"
    base = knode.init_residual(knode.architecture("hardware"), seed=0)
    rng = np.random.default_rng(0)
    arrays = {
        k: (
            rng.normal(scale=0.5, size=v.shape)
            if k.startswith("force.") and "scale" not in k
            else v
        )
        for k, v in base.arrays().items()
    }
    return knode.from_arrays(
        base.arch, arrays, base.input_mean, base.input_std
    ), "fixed random hardware-size network (no shipped model)"


def variant_times(model_path: Path | None) -> dict[str, dict[str, float]]:
    cfg = load_config(ROOT / "config" / "two_stack.toml")
    out = {}
    for variant in VARIANTS:
        ctrl = {
            k: replace(v, variant=variant, knode_model=str(model_path or ""))
            for k, v in cfg.controllers.items()
        }
        result = simulate(replace(cfg, controllers=ctrl), seed=0)
        times = np.concatenate([_solve_times(result, n) for n in result.vehicles])
        out[variant] = {
            "median_ms": float(np.median(times)),
            "p99_ms": float(np.percentile(times, 99)),
            "max_ms": float(np.max(times)),
            "solves": int(times.size),
        }
    return out


def _solve_times(result, vehicle: str) -> np.ndarray:
    return np.asarray(result.solve_ms[vehicle])


def step_response() -> dict[str, float]:
    from tools.step_response import settle_times

    return settle_times()


def _realtime_worker(rate_hz: float, seconds: float, model: str, fifo: bool, queue) -> None:
    res = knode.load_knode(model) if model else residual()[0]
    settings = ControllerSettings(variant="l1_knode_dw_mpc")
    ctrl = VehicleController("bench", settings, 0.034, 1.0 / rate_hz, residual=res)
    if fifo:  # as the runtime's controller processes run (groundstation/processes/common.py)
        set_realtime(40)
    state = ctrl.initial_state()
    n = settings.horizon_steps
    period = 1.0 / rate_hz
    late, ticks, solve = 0, 0, []
    start = time.perf_counter() + 0.2
    next_tick = start
    while next_tick < start + seconds:
        now = time.perf_counter()
        if now < next_tick:
            time.sleep(max(0.0, next_tick - now - 2e-4))
            while time.perf_counter() < next_tick:
                pass
        t = next_tick - start
        x = np.r_[0.3 * np.sin(0.4 * t), 0, 0.8, 0.12 * np.cos(0.4 * t), 0, 0, 0, 0, 0, 1.0]
        above = np.r_[x[0] + 0.05 * np.sin(t), 0, 1.0, x[3], 0, 0, 0, 0, 0, 1.0]
        ref = np.tile(np.r_[x[0], 0, 0.8, x[3], 0, 0], (n + 1, 1))
        state, out = ctrl.step(state, x, [above], t, ref)
        solve.append(out.solve_ms)
        ticks += 1
        next_tick += period
        if time.perf_counter() > next_tick:
            late += 1
            while next_tick < time.perf_counter():  # skip missed ticks, keep the grid
                next_tick += period
    queue.put(
        {
            "rate_hz": rate_hz,
            "ticks": ticks,
            "late": late,
            "median_ms": float(np.median(solve)),
            "p99_ms": float(np.percentile(solve, 99)),
        }
    )


def realtime(seconds: float, model: str, fifo: bool) -> list[dict[str, float]]:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [
        ctx.Process(target=_realtime_worker, args=(r, seconds, model, fifo, queue))
        for r in (400.0, 400.0, 200.0)
    ]
    for p in procs:
        p.start()
    results = [queue.get(timeout=seconds + 120) for _ in procs]
    for p in procs:
        p.join(timeout=10)
    return sorted(results, key=lambda r: -r["rate_hz"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="real-time run length")
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--no-realtime",
        action="store_true",
        help="keep the default scheduler (no SCHED_FIFO) in the real-time run",
    )
    parser.add_argument("--only-realtime", action="store_true")
    args = parser.parse_args()
    model, model_note = residual()
    shipped = knode.default_model_path()
    model_path = shipped if shipped.with_suffix(".npz").exists() else None
    if model_path is None:
        fallback = ROOT / ".cache" / "bench_knode"
        fallback.parent.mkdir(exist_ok=True)
        knode.save_knode(model, fallback)
        model_path = fallback
    figures: dict = {
        "machine": f"{platform.machine()} {platform.processor()} {mp.cpu_count()} cpu",
        "knode_model": model_note,
    }
    print(f"KNODE-DW residual: {model_note}")
    if not args.only_realtime:
        print(f"{'variant':18} {'median ms':>10} {'p99 ms':>8} {'max ms':>8} {'solves':>7}")
        for variant, f in variant_times(model_path).items():
            figures[variant] = f
            print(
                f"{variant:18} {f['median_ms']:10.3f} {f['p99_ms']:8.3f} "
                f"{f['max_ms']:8.3f} {f['solves']:7d}"
            )
        steps = step_response()
        figures["step_response"] = steps
        print(
            "step response (nominal MPC, undisturbed plant): "
            + ", ".join(f"{k} {v:.2f}" for k, v in steps.items())
        )
    rt = realtime(args.seconds, str(model_path), fifo=not args.no_realtime)
    figures["realtime_400_400_200"] = rt
    sched = "default scheduler" if args.no_realtime else "SCHED_FIFO"
    print(f"real time, {args.seconds:.0f} s, L1 KNODE-DW, one process per vehicle, {sched}:")
    for r in rt:
        print(
            f"  {r['rate_hz']:5.0f} Hz: {r['late']} late of {r['ticks']} ticks, solve median "
            f"{r['median_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms"
        )
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
