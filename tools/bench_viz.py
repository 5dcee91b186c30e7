"""Benchmark of the rerun view: cost of ThrottledView.offer and of one flush, 3 vehicles.

Offers the synthetic I-stack flight (groundstation.viz.synthetic: states 120 Hz, commands,
references, timing and diagnostics 400 Hz per vehicle) and times, on a real .rrd sink:

- offer: microseconds per message (dict and list work only), by message type;
- one 3D flush (state, reference, prediction of every vehicle, ms) at the viewer rate;
- one series flush (every time series of 1 / series_rate s of samples, ms);
- the viewer's CPU share: offers per second x offer cost + flushes per second x their cost.

Prints a table; with ``--json`` the last line is one JSON object of the figures.
Usage: ``python -m tools.bench_viz [--vehicles 3] [--repeats 20] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from groundstation.viz import FlightView, SceneSpec
from groundstation.viz.synthetic import flight_messages
from groundstation.viz.throttle import ThrottledView


def _names(n: int) -> tuple[str, ...]:
    return tuple(f"cf{i + 1}" for i in range(n))


def offer_costs(vehicles: int, directory: Path) -> dict[str, float]:
    """Mean microseconds per offer, overall and per message type (best of 3 passes)."""
    msgs = list(flight_messages(_names(vehicles), duration_s=2.0))
    best: dict[str, float] = defaultdict(lambda: math.inf)
    for rep in range(3):
        view = FlightView.open(
            SceneSpec(_names(vehicles)), "bench", "save", directory / f"o{rep}.rrd"
        )
        throttle = ThrottledView(view, max_samples=10**6)
        per_type: dict[str, list[float]] = defaultdict(list)
        clock = time.perf_counter
        start_all = clock()
        for msg in msgs:
            start = clock()
            throttle.offer(msg)
            per_type[type(msg).__name__].append(clock() - start)
        total = clock() - start_all
        best["offer_mean_us"] = min(best["offer_mean_us"], total / len(msgs) * 1e6)
        for name, times in per_type.items():
            key = f"offer_{name}_us"
            best[key] = min(best[key], statistics.fmean(times) * 1e6)
        view.close()
    return dict(best)


def flush_costs(vehicles: int, repeats: int, directory: Path) -> dict[str, float]:
    """Median milliseconds of one 3D flush and of one series flush (0.2 s of samples)."""
    names = _names(vehicles)
    view = FlightView.open(SceneSpec(names), "bench", "save", directory / "flush.rrd")
    throttle = ThrottledView(view, rate_hz=30.0, series_rate_hz=5.0)
    msgs = list(flight_messages(names, duration_s=0.2 * (repeats + 1)))
    scene_ms, series_ms = [], []
    window, t_next = 0.2, 0.2
    for msg in msgs:
        if msg.t_s >= t_next:
            start = time.perf_counter()
            throttle._flush_scene()
            scene_ms.append((time.perf_counter() - start) * 1e3)
            start = time.perf_counter()
            throttle._flush_series()
            series_ms.append((time.perf_counter() - start) * 1e3)
            t_next += window
        throttle.offer(msg)
    view.close()
    return {
        "flush_3d_ms": statistics.median(scene_ms),
        "flush_series_ms": statistics.median(series_ms),
        "messages_per_series_flush": round(len(msgs) / (repeats + 1)),
    }


def measure(vehicles: int, repeats: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        figures = {"vehicles": vehicles}
        figures.update(offer_costs(vehicles, Path(tmp)))
        figures.update(flush_costs(vehicles, repeats, Path(tmp)))
    offers_per_s = vehicles * (120.0 + 4 * 400.0) + 60.0
    figures["offers_per_s"] = offers_per_s
    figures["viewer_cpu_percent"] = 100.0 * (
        offers_per_s * figures["offer_mean_us"] * 1e-6
        + 30.0 * figures["flush_3d_ms"] * 1e-3
        + 5.0 * figures["flush_series_ms"] * 1e-3
    )
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=20, help="timed flushes")
    parser.add_argument("--json", action="store_true", help="end with one JSON line")
    args = parser.parse_args()
    figures = measure(args.vehicles, args.repeats)
    print(f"{'figure':34s} {'value':>10s}")
    for key, value in figures.items():
        print(f"{key:34s} {value:10.2f}")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
