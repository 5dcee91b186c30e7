"""What a flight achieved, as the commands print it: the process graph's FlightReport (the
summary ``dry-run`` prints: tracking, late ticks, latencies, all from the flight log) and
the in-process simulator's table (:func:`format_sim_summary`).

Over the tracking window (take-off start to the end of the reference, cut short by an abort):

- tracking (RMSE and z_max, groundstation.metrics) over the formation segment only (end of
  take-off to start of landing): the mock plant's true states when there is a plant, else
  the mocap states, against the team reference;
- ground latency: the control tick's start -> the command handed to the link (the solves of
  every vehicle on that radio, one after the other, and the hop to the link process):
  ``t_s - tick_t_s`` of the link processes' ``commands`` rows;
- reaction: a new mocap frame's arrival at the ground -> the first command computed from it
  handed to the link (includes the wait for the next tick): ``t_s - state_t_s`` of the first
  command per frame;
- frame age: the same over every command (a frame is used for up to one mocap period; the
  controllers' delay compensation predicts across it): reported, not a target;
- late ticks (groundstation.loop.ticker): ticks whose command reached the link after the
  tick's deadline, or that were skipped after a stall, from the controllers' ``timing``
  rows;
- failsafes: the vehicles a link guard took over (and did not hand back) or cut, or the
  supervisor cut, before the flight's end (the first such event of each). A flight with one
  is not "completed", even when the sequence ran to its end: under a heavy load every
  controller once lost its state at take-off, every vehicle was landed by its link guard,
  and the team's empty reference ran on to "done".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from groundstation import metrics
from groundstation.loop.link_guard import HANDED_BACK, LANDED
from models.flightlog import FlightLogError, read_flight_log

TRACKING_PHASES = ("takeoff", "formation_hold", "trajectory", "land")
FAILSAFE_EVENTS = ("link_failsafe", "vehicle_cut")
NOT_TICKS = ("zero", "cut", "idle")


def _pct(values, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


@dataclass(frozen=True)
class VehicleSummary:
    rmse_m: float
    z_max_m: float
    samples: int
    late_ticks: int
    ticks: int
    latency_p50_ms: float
    latency_p99_ms: float
    reaction_p50_ms: float
    reaction_p99_ms: float
    ground_p50_ms: float
    ground_p99_ms: float
    compute_p99_ms: float


@dataclass(frozen=True)
class FlightReport:
    run_dir: Path
    recording: Path | None
    phases: list = field(default_factory=list)
    aborted: str = ""
    vehicles: dict[str, VehicleSummary] = field(default_factory=dict)
    exit_codes: dict[str, int] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)
    failsafes: dict[str, str] = field(default_factory=dict)  # vehicle -> its first failsafe

    @property
    def completed(self) -> bool:
        """The nominal sequence ran to its end (no abort) and no vehicle left it on a
        failsafe."""
        ended = [t.target for t in self.phases][-2:] == ["disarm", "done"]
        return not self.aborted and not self.failsafes and ended

    @property
    def grounded(self) -> bool:
        """The flight ended without taking off (a refusal on the pads, or before)."""
        return "takeoff" not in [t.target for t in self.phases]

    def verdict(self) -> str:
        """One line: completed, aborted (why), or ended with the vehicles that failed safe."""
        if self.completed:
            return "flight completed"
        if self.grounded:
            return f"flight ENDED ON THE GROUND: {self.aborted or 'it never took off'}"
        if self.aborted or not self.failsafes:
            return f"flight ABORTED: {self.aborted or 'the sequence did not reach done'}"
        who = "; ".join(f"{v}: {why}" for v, why in self.failsafes.items())
        return f"flight ENDED WITH FAILSAFES ({who})"

    def text(self) -> str:
        lines = [self.verdict()]
        if self.aborted and self.failsafes:
            lines += [f"  {v}: {why}" for v, why in self.failsafes.items()]
        if not self.grounded:
            lines += self._flown()
        if self.cpu_s:
            cpu = ", ".join(f"{n} {c:.1f}" for n, c in self.cpu_s.items())
            lines.append(f"CPU seconds per process: {cpu}")
        bad = {n: c for n, c in self.exit_codes.items() if c not in (0, -15)}
        if bad:
            lines.append(f"processes that did not exit cleanly: {bad}")
        lines.append(f"flight logs: {self.run_dir}")
        if self.recording is not None:
            lines.append(f"recording: {self.recording}")
        return "\n".join(lines)

    def _flown(self) -> list[str]:
        """The table of the flight: tracking and timing per vehicle."""
        lines = []
        lines.append(
            f"{'vehicle':8} {'RMSE m':>8} {'z_max m':>8} {'late':>5} {'ticks':>6} "
            f"{'ground p50/p99':>15} {'react p50/p99':>14} {'age p50/p99':>12}"
        )
        for v, s in self.vehicles.items():
            lines.append(
                f"{v:8} {s.rmse_m:8.3f} {s.z_max_m:8.3f} {s.late_ticks:5d} {s.ticks:6d} "
                f"{s.ground_p50_ms:7.2f}/{s.ground_p99_ms:<7.2f} "
                f"{s.reaction_p50_ms:6.2f}/{s.reaction_p99_ms:<7.2f} "
                f"{s.latency_p50_ms:5.2f}/{s.latency_p99_ms:<6.2f}"
            )
        lines.append(
            "RMSE / z_max over the formation segment (plant truth vs reference); ms: ground = "
            "tick start -> command handed to the link; react = a new mocap frame's arrival -> "
            "the first command from it handed to the link; age = the frame's age when a "
            "command uses it (predicted across by the controllers); the simulated mocap and "
            "radio delays are not included."
        )
        return lines


def _tracking(config, log, refs, window, ref0):
    out = {}
    for v in config.vehicle_names:
        sources = log.sources(v)
        source = "plant" if "plant" in sources else "mocap" if "mocap" in sources else None
        if source is None or window is None:
            out[v] = metrics.TrackingMetrics(math.nan, math.nan, 0)
            continue
        t, x = log.states(v, source)
        ref = refs[v].sample(t - ref0)[:, :3] if t.size else np.zeros((0, 3))
        out[v] = metrics.tracking(t, x[:, :3], ref, window)
    return out


def _rows(log, stream: str, vehicle: str, window) -> dict[str, np.ndarray]:
    table = log.tables[stream]
    keep = table["vehicle"] == vehicle
    if window is not None:
        keep &= (table["t_s"] >= window[0]) & (table["t_s"] <= window[1])
    else:
        keep &= False
    return {k: col[keep] for k, col in table.items()}


def _latencies(rows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(every command's frame age, first command per frame's reaction, ground latency) [ms]
    of the commands a controller made."""
    ok = (rows["status"] != "failsafe") & np.isfinite(rows["state_t_s"])
    ok &= np.isfinite(rows["tick_t_s"])
    t, state_t, tick_t = rows["t_s"][ok], rows["state_t_s"][ok], rows["tick_t_s"][ok]
    age = (t - state_t) * 1e3
    first = np.r_[True, np.diff(state_t) != 0.0] if state_t.size else np.zeros(0, bool)
    return age, age[first], (t - tick_t) * 1e3


def _late(rows) -> tuple[int, int, np.ndarray]:
    """(late ticks, ticks, compute times [ms]) of a controller's timing rows."""
    ticking = ~np.isin(rows["status"], NOT_TICKS)
    late = rows["late_ticks"]
    if not ticking.any():
        return 0, 0, np.zeros(0)
    first = int(np.argmax(ticking))
    before = int(late[first - 1]) if first > 0 else 0
    return int(late[ticking][-1]) - before, int(ticking.sum()), rows["solve_ms"][ticking]


def summarize(config, run_dir, refs, transitions, exit_codes, recording, aborted, cpu):
    """The FlightReport of a run (see the module docstring)."""
    ref0 = next((t.t_s for t in transitions if t.target == "takeoff"), None)
    segment = tracking_window = None
    if ref0 is not None:
        ph = next(iter(refs.values())).phase_times
        abort = next((t.t_s for t in transitions if t.target == "abort"), math.inf)
        segment = (ref0 + ph["takeoff"][1], min(ref0 + ph["land"][0], abort))
        tracking_window = (ref0, min(ref0 + ph["land"][1], abort))
    empty = metrics.TrackingMetrics(math.nan, math.nan, 0)
    try:
        log = read_flight_log(run_dir)
        track = _tracking(config, log, refs, segment, ref0)
    except (FlightLogError, OSError, ValueError):
        log, track = None, dict.fromkeys(config.vehicle_names, empty)
    vehicles = {}
    for v in config.vehicle_names:
        lat = react = ground = compute = np.zeros(0)
        late = ticks = 0
        if log is not None:
            lat, react, ground = _latencies(_rows(log, "commands", v, tracking_window))
            late, ticks, compute = _late(_rows(log, "timing", v, tracking_window))
        vehicles[v] = VehicleSummary(
            track[v].rmse_m, track[v].z_max_m, track[v].samples, late, ticks,
            _pct(lat, 50), _pct(lat, 99), _pct(react, 50), _pct(react, 99),
            _pct(ground, 50), _pct(ground, 99), _pct(compute, 99),
        )  # fmt: skip
    done = next((t.t_s for t in transitions if t.target == "done"), math.inf)
    failsafes = first_failsafes(log.events() if log is not None else [], done)
    return FlightReport(Path(run_dir), recording, list(transitions), aborted, vehicles,
                        dict(exit_codes), cpu, failsafes)  # fmt: skip


def first_failsafes(events, until_s: float = math.inf) -> dict[str, str]:
    """Vehicle -> ``"<t> s, <source>: <detail>"`` of its first failsafe event before
    ``until_s`` (FAILSAFE_EVENTS; events without a vehicle are about a process). A takeover
    its link guard handed back (the state came back within the guard's window) is no
    failsafe, and neither is the cut that ends a landing (``LANDED``)."""
    out: dict[str, str] = {}
    for e in sorted(events, key=lambda e: e.t_s):
        if e.kind not in FAILSAFE_EVENTS or not e.vehicle or e.t_s >= until_s:
            continue
        if e.detail.startswith(HANDED_BACK):
            out.pop(e.vehicle, None)
        elif e.vehicle not in out and not e.detail.startswith(LANDED):
            out[e.vehicle] = f"{e.t_s:.2f} s, {e.source}: {e.detail}"
    return out


def format_sim_summary(result) -> str:
    """A table of one simulated flight: tracking, separation and timing per vehicle."""
    head = (
        f"{'vehicle':8} {'controller':16} {'rate':>5} {'RMSE m':>8} {'z_max m':>8} "
        f"{'min sep m':>9} {'solve p50/p99 ms':>17} {'late':>6} {'collided':>8}"
    )
    lines = [head, "-" * len(head)]
    for name, v in result.vehicles.items():
        sep = min(v.min_separation_m.values()) if v.min_separation_m else float("nan")
        lines.append(
            f"{name:8} {v.variant:16} {v.rate_hz:5.0f} {v.tracking.rmse_m:8.4f} "
            f"{v.tracking.z_max_m:8.4f} {sep:9.3f} "
            f"{v.timing.median_ms:8.2f}/{v.timing.p99_ms:<8.2f} "
            f"{v.timing.late_ticks:6d} {'yes' if v.collided else 'no':>8}"
        )
    ratio = result.sim_s / result.wall_s if result.wall_s else float("nan")
    lines.append(
        f"simulated {result.sim_s:.1f} s in {result.wall_s:.1f} s wall ({ratio:.1f}x real time)"
    )
    return "\n".join(lines)
