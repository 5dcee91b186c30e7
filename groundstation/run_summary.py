"""What a flight through the process graph achieved: tracking, late ticks, latency; the
summary ``dry-run`` prints. Everything but tick->radio comes from the flight log.

Over the tracking window (take-off start to the end of the reference, cut short by an abort):

- tracking (RMSE and z_max, groundstation.metrics) over the formation segment only (end of
  take-off to start of landing): the mock plant's true states when there is a plant, else
  the mocap states, against the team reference;
- latency: mocap frame time stamp -> command leaving the radio process, every command the
  radio sent from a controller (so it includes the wait for the control tick after the frame
  arrived): ``t_s - state_t_s`` of the radio's ``commands`` rows;
- reaction: the same for the first command computed from each new frame;
- late ticks: controller ticks whose command was published after the next tick's time (or
  skipped after a stall), from the controllers' ``timing`` rows;
- tick -> radio: controller tick start -> command leaving the radio (compute and two bus
  hops), from the radios' TimingStats the launcher saw on the bus (one every 20 ms).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from groundstation import metrics
from models.flightlog import FlightLogError, read_flight_log

TRACKING_PHASES = ("takeoff", "formation_hold", "trajectory", "land")
NOT_TICKS = ("zero", "cut", "idle")


def _pct(values, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


class TimingCollector:
    """Radio TimingStats seen while the team tracks its reference: tick -> radio times."""

    def __init__(self, config) -> None:
        self.radios = set(config.radios)
        self.tick_to_radio_ms: dict[str, list[float]] = defaultdict(list)

    def add(self, msgs, phase: str) -> None:
        if phase not in TRACKING_PHASES:
            return
        for m in msgs:
            if m.process in self.radios and m.status != "failsafe":
                self.tick_to_radio_ms[m.vehicle].append(m.solve_ms)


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
    tick_to_radio_p50_ms: float
    tick_to_radio_p99_ms: float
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

    @property
    def completed(self) -> bool:
        """The nominal sequence ran to its end (no abort)."""
        return not self.aborted and [t.target for t in self.phases][-2:] == ["disarm", "done"]

    def text(self) -> str:
        lines = [f"flight {'completed' if self.completed else 'ABORTED: ' + self.aborted}"]
        lines.append(
            f"{'vehicle':8} {'RMSE m':>8} {'z_max m':>8} {'late':>5} {'ticks':>6} "
            f"{'lat p50':>8} {'lat p99':>8} {'react p50':>9} {'react p99':>9} "
            f"{'tick->radio p99':>15}"
        )
        for v, s in self.vehicles.items():
            lines.append(
                f"{v:8} {s.rmse_m:8.3f} {s.z_max_m:8.3f} {s.late_ticks:5d} {s.ticks:6d} "
                f"{s.latency_p50_ms:8.2f} {s.latency_p99_ms:8.2f} {s.reaction_p50_ms:9.2f} "
                f"{s.reaction_p99_ms:9.2f} {s.tick_to_radio_p99_ms:15.2f}"
            )
        lines.append(
            "RMSE / z_max over the formation segment (plant truth vs reference); latencies in "
            "ms from the mocap frame's ground time stamp to the command leaving the radio "
            "process (lat: every command; react: first command after each new frame); "
            "the simulated mocap and radio delays are not included."
        )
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


def _latencies(rows) -> tuple[np.ndarray, np.ndarray]:
    """(every command's latency, first command per frame's latency) [ms]."""
    ok = (rows["status"] != "failsafe") & np.isfinite(rows["state_t_s"])
    t, state_t = rows["t_s"][ok], rows["state_t_s"][ok]
    latency = (t - state_t) * 1e3
    first = np.r_[True, np.diff(state_t) != 0.0] if state_t.size else np.zeros(0, bool)
    return latency, latency[first]


def _late(rows) -> tuple[int, int, np.ndarray]:
    """(late ticks, ticks, compute times [ms]) of a controller's timing rows."""
    ticking = ~np.isin(rows["status"], NOT_TICKS)
    late = rows["late_ticks"]
    if not ticking.any():
        return 0, 0, np.zeros(0)
    first = int(np.argmax(ticking))
    before = int(late[first - 1]) if first > 0 else 0
    return int(late[ticking][-1]) - before, int(ticking.sum()), rows["solve_ms"][ticking]


def summarize(config, run_dir, refs, transitions, timing, exit_codes, recording, aborted, cpu):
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
        lat = react = compute = np.zeros(0)
        late = ticks = 0
        if log is not None:
            lat, react = _latencies(_rows(log, "commands", v, tracking_window))
            late, ticks, compute = _late(_rows(log, "timing", v, tracking_window))
        hop = timing.tick_to_radio_ms[v]
        vehicles[v] = VehicleSummary(
            track[v].rmse_m, track[v].z_max_m, track[v].samples, late, ticks,
            _pct(lat, 50), _pct(lat, 99), _pct(react, 50), _pct(react, 99),
            _pct(hop, 50), _pct(hop, 99), _pct(compute, 99),
        )  # fmt: skip
    return FlightReport(
        Path(run_dir), recording, list(transitions), aborted, vehicles, dict(exit_codes), cpu
    )
