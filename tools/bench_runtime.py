"""Benchmark the process graph on this machine against the real-time targets.

1. ``--runs`` dry-runs of the main job (config/tight_istack.toml, or --config) in a row: per
   vehicle the late ticks (groundstation.loop.ticker: a command handed to the link after its
   tick's deadline, or a tick skipped), the ground latency (tick start -> command handed to
   the link), the reaction (a new mocap frame's arrival -> the first command from it handed
   to the link) and the frame age when used (reported, not a target).
2. ``--long-s``: one long flight of the same setup (a long hold and a slow traverse), with
   each process's resident memory sampled every MEMORY_PERIOD_S from the start of the hold
   to the end of the flight, landed or aborted (growth and peak in MiB).
3. A sweep at 200 Hz: N = 1..--max-vehicles vehicles 0.6 m apart on a line (no downwash),
   ``--per-radio`` vehicles per radio (a controller process and a link process each): the
   largest N within the bounds.

Targets (docs/runtime.md): late ticks <= 0.1 % per vehicle in every run; ground latency p99
<= 1.5 ms; reaction p99 <= 3 ms at 400 Hz and <= 6 ms at 200 Hz. Prints a table per part and
with --json one JSON object of every figure as its last line. The simulated mocap latency and
radio delay are not in any figure. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from groundstation.config import load_config
from groundstation.config.dump import write_config
from groundstation.launch import Launcher, LaunchOptions

ROOT = Path(__file__).resolve().parents[1]
LATE_MAX = 0.001
GROUND_P99_MS = 1.5
REACT_P99_MS = {400.0: 3.0, 200.0: 6.0}


def sweep_config(n: int, per_radio: int, variant: str, hold_s: float) -> str:
    """A flight setup of ``n`` vehicles at 200 Hz on ceil(n / per_radio) fake Crazyradios
    (cflib on the fake dongle, as in the dry-run)."""
    lines = ["schema_version = 1"]
    names = [f"cf{i + 1}" for i in range(n)]
    for i, v in enumerate(names):
        x = 0.6 * i
        lines += [
            f"[vehicles.{v}]", f'radio_uri = "radio://{i // per_radio}/80/2M/E7E7E7E7{i:02X}"',
            f'mocap_body = "{v}"',
            "mass_kg = 0.034", f"pad_m = [{x}, 0.0, 0.0]", f"[vehicles.{v}.thrust]",
            'firmware = "2026.04"', "max_thrust_per_motor_n = 0.18", "battery_compensated = true",
        ]  # fmt: skip
    for r in range(0, n, per_radio):
        group = ", ".join(f'"{v}"' for v in names[r : r + per_radio])
        lines += [
            f"[radios.radio_{r // per_radio}]", 'link = "cflib"', 'dongle = "fake"',
            f'uri_prefix = "radio://{r // per_radio}"', "command_rate_hz = 200.0",
            f"vehicles = [{group}]", f"capacity_packets_s = {880.0 if per_radio == 1 else 440.0}",
        ]  # fmt: skip
    slots = "\n".join(f"{v} = [{0.6 * i}, 0.0, 0.0]" for i, v in enumerate(names))
    lines += [
        "[formation]", 'name = "line"', "centre_start_m = [0.0, 0.0, 0.8]",
        "[formation.slots]", slots,
        "[trajectory]", "takeoff_s = 2.5", f"settle_s = {hold_s}", "traverse_m = [0.2, 0.0, 0.0]",
        "speed_m_s = 0.4", "hold_end_s = 0.5", "land_s = 2.5",
        "[controllers.default]", f'variant = "{variant}"',
        "[supervisor.separation]", "xy_m = 0.1", "z_m = 0.2",
        "[supervisor.geofence]", "min_m = [-1.0, -1.0, -0.1]",
        f"max_m = [{0.6 * n + 1.0}, 1.0, 2.0]",
        "[viewer]", 'mode = "off"',
    ]  # fmt: skip
    return "\n".join(lines) + "\n"


BATTERY_FLIGHT_S = 120.0
"""The long flight measures the graph, not the battery: its plant's batteries hold charge for
the same draw as this long a flight would make with the stock pack [s] (the tight I-stack's
bottom vehicle, at 1.6 x its hover thrust, reaches the critical 3.7 V in a few minutes)."""


SETTLE_MAX_S = 600.0
"""The longest hover a trajectory table allows, in the slots and at the end [s]."""


def long_config(path: Path, out: Path, seconds: float) -> Path:
    """``path``'s setup with a hold and a slow 2 m traverse making it about ``seconds`` long;
    beyond BATTERY_FLIGHT_S the plant's battery capacity grows with the flight."""
    cfg = load_config(path)
    fw = cfg.plant.firmware
    scale = max(seconds / BATTERY_FLIGHT_S, 1.0)
    firmware = dataclasses.replace(fw, battery_capacity_ah=fw.battery_capacity_ah * scale)
    cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, firmware=firmware))
    hold = min(max(seconds / 2.0 - 10.0, 1.0), SETTLE_MAX_S)
    end_hold = min(max(seconds - 2.0 * hold - 20.0, 0.0) / 2.0, SETTLE_MAX_S)
    speed = 2.0 / max(seconds - hold - end_hold - 10.0, 1.0)
    traj = dataclasses.replace(cfg.trajectory, settle_s=hold, traverse_m=(2.0, 0.0, 0.0),
                               speed_m_s=speed, hold_end_s=end_hold)  # fmt: skip
    fence = dataclasses.replace(cfg.supervisor.geofence,
                                max_m=(max(cfg.supervisor.geofence.max_m[0], 3.5),
                                       *cfg.supervisor.geofence.max_m[1:]))  # fmt: skip
    sup = dataclasses.replace(cfg.supervisor, geofence=fence)
    return write_config(dataclasses.replace(cfg, trajectory=traj, supervisor=sup), out)


def rss_mib(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


MEMORY_PERIOD_S = 30.0
"""How often the long flight samples each process's resident memory [s]."""


def fly(config: Path, root: Path, realtime: bool, sample_memory: bool = False) -> dict:
    """One flight's figures; with ``sample_memory`` each process's resident memory from the
    formation hold on, every MEMORY_PERIOD_S until the flight ends (landed or aborted)."""
    samples: list[tuple[float, dict[str, float]]] = []
    holding = threading.Event()
    stop = threading.Event()

    def on_phase(phase, launcher):
        if phase == "formation_hold":
            holding.set()

    def sample(launcher):
        holding.wait()
        while True:
            alive = {n: c for n, c in launcher.children.items() if c.popen.poll() is None}
            samples.append((time.monotonic(), {n: rss_mib(c.popen.pid) for n, c in alive.items()}))
            if stop.wait(MEMORY_PERIOD_S):
                return

    launcher = Launcher(LaunchOptions(config, root, "off", realtime=realtime, on_phase=on_phase))
    sampler = threading.Thread(target=sample, args=(launcher,), daemon=True)
    if sample_memory:
        sampler.start()
    try:
        report = launcher.run()
    finally:
        stop.set()
        holding.set()
    rates = {v: launcher.config.radios[launcher.config.radio_of(v)].command_rate_hz
             for v in launcher.config.vehicle_names}  # fmt: skip
    out = {"completed": report.completed, "aborted": report.aborted, "cpu_s": report.cpu_s,
           "failsafes": report.failsafes, "vehicles": {}}  # fmt: skip
    for v, s in report.vehicles.items():
        due = max(s.ticks, 1)
        out["vehicles"][v] = {
            "rate_hz": rates[v], "late_ticks": s.late_ticks, "ticks": s.ticks,
            "late_fraction": s.late_ticks / due,
            "ground_p50_ms": s.ground_p50_ms, "ground_p99_ms": s.ground_p99_ms,
            "reaction_p50_ms": s.reaction_p50_ms, "reaction_p99_ms": s.reaction_p99_ms,
            "age_p50_ms": s.latency_p50_ms, "age_p99_ms": s.latency_p99_ms,
            "compute_p99_ms": s.compute_p99_ms, "rmse_m": s.rmse_m, "z_max_m": s.z_max_m,
        }  # fmt: skip
    out.update(memory_figures(samples))
    return out


def memory_figures(samples: list[tuple[float, dict[str, float]]]) -> dict:
    """Per process, from its first to its last sample alive (a sample taken while the
    launcher stops its children holds fewer processes, or none): growth and last RSS [MiB],
    the longest such window [s] and the peak."""
    series: dict[str, list[tuple[float, float]]] = {}
    for t, rss in samples:
        for name, mib in rss.items():
            if math.isfinite(mib):
                series.setdefault(name, []).append((t, mib))
    series = {n: s for n, s in series.items() if len(s) >= 2}
    if not series:
        return {}
    return {
        "rss_growth_mib": {n: s[-1][1] - s[0][1] for n, s in series.items()},
        "rss_mib": {n: s[-1][1] for n, s in series.items()},
        "rss_window_s": max(s[-1][0] - s[0][0] for s in series.values()),
        "rss_peak_mib": {n: max(m for _, m in s) for n, s in series.items()},
    }


def within(fig: dict) -> bool:
    """Whether a flight met every target."""
    if not fig["completed"]:
        return False
    for f in fig["vehicles"].values():
        react = REACT_P99_MS.get(f["rate_hz"], 6.0)
        if f["late_fraction"] > LATE_MAX or f["ground_p99_ms"] > GROUND_P99_MS:
            return False
        if f["reaction_p99_ms"] > react:
            return False
    return True


def table(title: str, fig: dict) -> None:
    state = "completed" if fig["completed"] else "ABORTED " + fig["aborted"]
    if fig.get("failsafes") and not fig["aborted"]:
        state = "failsafes: " + ", ".join(fig["failsafes"])
    print(f"\n{title}: {state}; within targets: {'yes' if within(fig) else 'NO'}")
    print(
        f"{'vehicle':8} {'Hz':>4} {'late':>5} {'ticks':>6} {'late %':>7} "
        f"{'ground p50/p99':>15} {'react p50/p99':>14} {'age p50/p99':>12} {'RMSE m':>7}"
    )
    for v, f in fig["vehicles"].items():
        late = 100 * f["late_fraction"]
        print(f"{v:8} {f['rate_hz']:4.0f} {f['late_ticks']:5d} {f['ticks']:6d} {late:7.3f} "
              f"{f['ground_p50_ms']:7.2f}/{f['ground_p99_ms']:<7.2f} "
              f"{f['reaction_p50_ms']:6.2f}/{f['reaction_p99_ms']:<7.2f} "
              f"{f['age_p50_ms']:5.2f}/{f['age_p99_ms']:<6.2f} {f['rmse_m']:7.3f}")  # fmt: skip
    if fig.get("cpu_s"):
        print("CPU s: " + ", ".join(f"{n} {c:.1f}" for n, c in fig["cpu_s"].items()))
    if fig.get("rss_growth_mib"):
        print(
            f"RSS growth MiB over {fig['rss_window_s']:.0f} s (hold start -> the flight's end): "
            + ", ".join(f"{n} {g:+.1f}" for n, g in fig["rss_growth_mib"].items())
        )
        print("RSS MiB at the end: "
              + ", ".join(f"{n} {m:.0f}" for n, m in fig["rss_mib"].items()))  # fmt: skip


def load_sampler(stop: threading.Event, out: list) -> None:
    while not stop.wait(1.0):
        out.append(os.getloadavg()[0])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, default=ROOT / "config" / "tight_istack.toml")
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--long-s", type=float, default=120.0, help="0: no long flight")
    p.add_argument("--max-vehicles", type=int, default=6, help="0: no sweep")
    p.add_argument("--per-radio", type=int, default=2)
    p.add_argument("--hold-s", type=float, default=3.0)
    p.add_argument("--variant", default="l1_knode_dw_mpc")
    p.add_argument("--realtime", action="store_true", help="SCHED_FIFO by role (opt-in)")
    p.add_argument("--run-root", type=Path, default=None,
                   help="keep every flight's logs here (default: a temporary directory)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    result = {"load_average_at_start": os.getloadavg(), "cpus": os.cpu_count(),
              "realtime": args.realtime}  # fmt: skip
    loads: list[float] = []
    stop = threading.Event()
    threading.Thread(target=load_sampler, args=(stop, loads), daemon=True).start()
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="bench-runtime-") as tmp:
        root = Path(tmp) if args.run_root is None else args.run_root
        root.mkdir(parents=True, exist_ok=True)
        runs = []
        for k in range(args.runs):
            runs.append(fly(args.config, root, args.realtime))
            table(f"dry-run {k + 1} of {args.runs} ({args.config.name})", runs[-1])
        result["runs"] = runs
        result["runs_within_targets"] = sum(within(r) for r in runs)
        if args.long_s > 0:
            cfg = long_config(args.config, root / "long.toml", args.long_s)
            result["long"] = fly(cfg, root, args.realtime, sample_memory=True)
            table(f"long flight (~{args.long_s:.0f} s)", result["long"])
        sweep = {}
        for n in range(1, args.max_vehicles + 1):
            cfg = root / f"sweep_{n}.toml"
            cfg.write_text(sweep_config(n, args.per_radio, args.variant, args.hold_s))
            sweep[n] = fly(cfg, root, args.realtime)
            table(f"{n} vehicle(s) at 200 Hz, {args.per_radio} per radio", sweep[n])
        result["sweep"] = sweep
        ok = [n for n, f in sweep.items() if within(f)]
        result["max_vehicles_within_targets"] = max(ok) if ok else 0
    stop.set()
    result["load_average_during"] = {"mean": sum(loads) / max(len(loads), 1),
                                     "max": max(loads, default=float("nan"))}  # fmt: skip
    result["wall_s"] = time.monotonic() - started
    print(f"\nruns within every target: {result['runs_within_targets']} of {args.runs}")
    if sweep:
        print(f"largest N at 200 Hz within the targets: {result['max_vehicles_within_targets']}")
    if args.json:
        print(json.dumps(result, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
