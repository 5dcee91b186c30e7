"""Identify the DW model's constants from flight logs in downwash (docs/identify.md).

    python -m tools.identify_downwash <flight-log dirs> [--out table.toml] [--free c_d,s]
        [--source mocap] [--dt 0.04] [--window-s 0.5] [--compare truth] [--json]

A least-squares fit of C_D and S (``--free`` adds b_d, z0, bias) to the vertical-acceleration
residuals of the logged vehicles below another (tools.identify.samples), the nominal model and
the thrust map taken as known; Newey-West 95 % intervals (tools.identify.fit). ``--out``
writes the controller-constants table a config points to with
``[controllers.<v>] downwash_file``. Bad input (not a flight log, no downwash samples) is one
line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from groundstation.control.settings import NOMINAL_MOTOR_LAG_S
from models import params
from models.downwash_table import DownwashTable, FitProvenance, JetOverride, table_text
from models.params import DragSet
from tools.identify.fit import PARAMETERS, FitResult, fit_downwash, start_values
from tools.identify.samples import SampleError, vertical_samples
from tools.knode.dataset import DEFAULT_COMMAND_LATENCY_S, ActuatorModel

ALIASES = {"c_d": "drag_coefficient", "s": "spread", "b_d": "b_d", "z0": "z0", "bias": "bias_m_s2"}
LABELS = {"drag_coefficient": "C_D", "spread": "S", "b_d": "B d", "z0": "z0", "bias_m_s2": "bias"}
DEFAULT_DT = 0.04  # [s]: mocap velocities differenced over 0.02 s double the residual rms
DEFAULT_WINDOW_S = 0.5  # [s]: ten correlation times of the plant's jet turbulence (0.05 s)


def _free(text: str) -> tuple[str, ...]:
    names = [n.strip().lower() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in ALIASES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"{text!r}: choose from {', '.join(ALIASES)}")
    return tuple(p for p in PARAMETERS if p in {ALIASES[n] for n in names})


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="identify the DW constants from flight logs")
    p.add_argument("logs", nargs="+", type=Path, help="flight-log directories")
    p.add_argument("--out", type=Path, help="write the identified table here (TOML)")
    p.add_argument("--free", type=_free, default=("drag_coefficient", "spread"),
                   help="parameters to fit, of c_d, s, b_d, z0, bias (default c_d,s)")  # fmt: skip
    p.add_argument("--source", default="mocap", help="state source to fit on (default mocap)")
    p.add_argument("--dt", type=float, default=DEFAULT_DT, help="resampling period [s]")
    p.add_argument("--window-s", type=float, default=DEFAULT_WINDOW_S,
                   help="lag window of the intervals [s]")  # fmt: skip
    p.add_argument("--start", default="controller", choices=("controller", "truth", "hardware"),
                   help="constant set to start from (and of the fixed constants)")  # fmt: skip
    p.add_argument("--compare", choices=("controller", "truth", "hardware"),
                   help="say whether this set's constants lie inside the intervals")  # fmt: skip
    p.add_argument(
        "--latency-s",
        type=float,
        default=DEFAULT_COMMAND_LATENCY_S,
        help="logged command to motors [s] (default: the ground's nominal)",
    )
    p.add_argument(
        "--motor-lag-s",
        type=float,
        default=NOMINAL_MOTOR_LAG_S,
        help="motor time constant [s] (default: the ground's nominal)",
    )
    p.add_argument("--json", action="store_true", help="end with one JSON line")
    return p


def _revision() -> str:
    from tools.record_training import _revision as revision

    return revision()


def table_of(result: FitResult, logs: list[Path], source: str) -> DownwashTable:
    v = result.values
    jet = JetOverride(v["b_d"], v["z0"]) if {"b_d", "z0"} & set(result.free) else None
    fit = FitProvenance(
        method="least squares on vertical-acceleration residuals, Newey-West 95 % intervals "
        f"(lag window {result.window} samples); tools.identify_downwash",
        logs=tuple(str(d) for d in logs),
        source=source,
        samples=result.n,
        free=result.free,
        rms_residual_m_s2=result.rms_fit_m_s2,
        interval95={k: tuple(lo_hi) for k, lo_hi in result.interval95.items()},
        code=_revision(),
    )
    return DownwashTable(DragSet(v["drag_coefficient"], v["spread"]), jet, fit)


def _print(result: FitResult, start: dict, compare: dict | None, counts: dict, args) -> dict:
    inside = {}
    used = sum(1 for c in counts.values() if c)
    print(f"{result.n} samples from {used} of {len(counts)} flights ({args.source} states, "
          f"dt {args.dt:g} s), lag window {args.window_s:g} s")  # fmt: skip
    head = f"{'':<6}{'start':>9}{'fit':>10}{'std':>9}{'95 % interval':>22}{'n_eff':>8}"
    print(head + (f"{args.compare:>12}" if compare else ""))
    for name in result.free:
        lo, hi = result.interval95[name]
        row = (f"{LABELS[name]:<6}{start[name]:>9.4g}{result.values[name]:>10.4g}"
               f"{result.std[name]:>9.2g}   [{lo:>8.4g}, {hi:>8.4g}]"
               f"{result.n_eff[name]:>8.0f}")  # fmt: skip
        if compare:
            inside[name] = bool(lo <= compare[name] <= hi)
            row += f"{compare[name]:>8.4g} {'in' if inside[name] else 'OUT'}"
        print(row)
    note = "" if result.converged else f"; NOT converged in {result.iterations} iterations"
    print(f"residual rms [m/s^2]: no DW {result.rms_data_m_s2:.3f}, start "
          f"{result.rms_start_m_s2:.3f}, fit {result.rms_fit_m_s2:.3f} "
          f"(explained {100 * result.explained:.1f} %){note}")  # fmt: skip
    return inside


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    base = params.downwash(args.start)
    try:
        actuator = ActuatorModel(args.latency_s, args.motor_lag_s)
        samples, counts = vertical_samples(args.logs, args.dt, args.source, actuator=actuator)
        result = fit_downwash(
            samples, base, args.free, window=max(1, round(args.window_s / args.dt))
        )
    except (SampleError, ValueError) as exc:
        print(f"identify_downwash: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    start = start_values(base)
    compare = start_values(params.downwash(args.compare)) if args.compare else None
    inside = _print(result, start, compare, counts, args)
    if args.out:
        table = table_of(result, args.logs, args.source)
        header = f"Identified DW constants ({len(args.logs)} flights), tools.identify_downwash"
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(table_text(table, header))
        print(f"table: {args.out}")
    if args.json:
        print(json.dumps({
            "samples": result.n, "flights": counts, "free": list(result.free),
            "values": result.values, "std": result.std,
            "interval95": {k: list(v) for k, v in result.interval95.items()},
            "n_eff": result.n_eff, "rms_m_s2": {
                "no_dw": result.rms_data_m_s2, "start": result.rms_start_m_s2,
                "fit": result.rms_fit_m_s2},
            "explained": result.explained, "converged": result.converged,
            "compare": {"set": args.compare, "inside": inside} if compare else None,
            "table": str(args.out) if args.out else None,
        }))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
