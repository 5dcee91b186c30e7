"""How much command latency the controllers tolerate: a flight in the simulator with the
plant's radio latency raised, each controller modelling its configured actuation delay or
the true latency.

    python -m tools.delay_margin [--config FILE] [--latency-ms 4 15 30 45 60]
                                 [--variants dw_mpc l1_dw_mpc] [--seeds 1 2] [--json]

The default flight is the process tests' two-stack (tests/processes/configs/kill_istack.toml:
cf1 0.3 m above cf3, 200 Hz). ``latency_ms`` is the plant's command latency
(``[plant.radio] latency_s``: from the tick's command to the firmware, jitter as configured);
the controller either keeps its ``actuation_delay_s`` ("configured", what a flight would
have) or is told the latency ("modelled"). Per latency, variant and model, the worst vehicle
over the seeds: RMSE and z_max over the flight [m], the standard deviation of z - z_ref over
the formation hold (the reference's settle phase) [m], where an oscillation shows, and
whether the plant reported a collision. The **margin** per variant and model is the largest
latency whose worst RMSE stays within ``MARGIN_FACTOR`` of the lowest latency's. In the
process graph the command latency is the state's age at the tick plus the link's and
cflib's queues (docs/runtime.md, "Measured"); this is what it must stay under. ``--json``:
one JSON object on the last line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from groundstation.config import load_config
from groundstation.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = ROOT / "tests" / "processes" / "configs" / "kill_istack.toml"
MARGIN_FACTOR = 2.0


def with_latency(cfg, latency_s: float, variant: str, modelled: bool):
    """``cfg`` with the plant's command latency ``latency_s`` and every vehicle on
    ``variant``, its actuation delay the latency when ``modelled``."""
    radio = dataclasses.replace(cfg.plant.radio, latency_s=latency_s)
    plant = dataclasses.replace(cfg.plant, radio=radio)
    controllers = {}
    for v, s in cfg.controllers.items():
        delay = latency_s if modelled else s.actuation_delay_s
        controllers[v] = dataclasses.replace(s, variant=variant, actuation_delay_s=delay)
    return dataclasses.replace(cfg, plant=plant, controllers=controllers)


def fly(cfg, seed: int) -> dict:
    """The worst vehicle's RMSE, z_max and hold z spread [m] of one flight, and collisions."""
    result = simulate(cfg, seed=seed)
    rmse = z_max = spread = 0.0
    collided = False
    for name, v in result.vehicles.items():
        trace = result.traces[name]
        t0, t1 = result.phase_times[name]["settle"]
        hold = (trace["t_s"] > t0) & (trace["t_s"] < t1)
        dz = trace["position_m"][hold, 2] - trace["reference_m"][hold, 2]
        rmse = max(rmse, _finite(v.tracking.rmse_m))
        z_max = max(z_max, _finite(v.tracking.z_max_m))
        spread = max(spread, _finite(float(np.std(dz))) if dz.size else math.inf)
        collided = collided or v.collided
    return {"rmse_m": rmse, "z_max_m": z_max, "hold_z_std_m": spread, "collided": collided}


def _finite(x: float) -> float:
    return x if math.isfinite(x) else math.inf


def sweep(cfg, latencies_ms, variants, seeds) -> dict:
    rows, margins = [], {}
    for variant in variants:
        for modelled in (False, True):
            model = "modelled" if modelled else "configured"
            worst = []
            for lat in latencies_ms:
                flights = [fly(with_latency(cfg, lat * 1e-3, variant, modelled), s) for s in seeds]
                row = {"variant": variant, "model": model, "latency_ms": lat,
                       **{k: max(f[k] for f in flights) for k in flights[0]}}  # fmt: skip
                rows.append(row)
                worst.append(row["rmse_m"])
            margins[f"{variant} {model}"] = margin(latencies_ms, worst)
    return {"rows": rows, "margin_ms": margins, "seeds": list(seeds)}


def margin(latencies_ms, worst_rmse_m) -> float:
    """The largest latency [ms] before the first whose worst RMSE leaves MARGIN_FACTOR of the
    lowest latency's (latencies in increasing order)."""
    best = latencies_ms[0]
    for lat, rmse in zip(latencies_ms, worst_rmse_m, strict=True):
        if not rmse <= MARGIN_FACTOR * worst_rmse_m[0]:
            break
        best = lat
    return best


def table(out: dict) -> str:
    lines = ["variant          model       latency ms  RMSE m   z_max m  hold z std m  coll."]
    for r in out["rows"]:
        lines.append(f"{r['variant']:16s} {r['model']:11s} {r['latency_ms']:10.0f}  "
                     f"{r['rmse_m']:7.3f}  {r['z_max_m']:7.3f}  {r['hold_z_std_m']:12.3f}  "
                     f"{'yes' if r['collided'] else 'no'}")  # fmt: skip
    lines.append(f"margin (worst RMSE within {MARGIN_FACTOR:g}x of the lowest latency's), "
                 f"seeds {out['seeds']}:")  # fmt: skip
    lines += [f"  {k}: {v:g} ms" for k, v in out["margin_ms"].items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    p.add_argument("--latency-ms", type=float, nargs="+", default=[4, 15, 30, 45, 60])
    p.add_argument("--variants", nargs="+", default=["dw_mpc", "l1_dw_mpc"])
    p.add_argument("--seeds", type=int, nargs="+", default=[1])
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    out = sweep(load_config(args.config), sorted(args.latency_ms), args.variants, args.seeds)
    print(table(out))
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
