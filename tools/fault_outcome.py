"""What a run of the fault matrix did (tools.fault_matrix): the row's fault, the outcome
measured from its flight log, and the table. The process rows (tools.fault_matrix), the
launcher's death (tools.fault_launcher) and the simulated rows (tools.fault_sim) all measure
with :func:`measure` here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from models.flightlog import FlightLogError, outcome, read_flight_log

if TYPE_CHECKING:
    from groundstation.launch import Launcher

CONFIGS = Path(__file__).resolve().parents[1] / "tests" / "processes" / "configs"
CONFIG = "kill_istack.toml"
INJECT_AFTER_S = 1.0  # into the formation hold
ACTING = ("verdict_", "link_failsafe", "controller_lost", "standby_took_over", "vehicle_cut",
          "process_restart", "emergency_stop", "phase")  # fmt: skip


@dataclass(frozen=True)
class Fault:
    """One row of the matrix: ``inject(launcher)`` (in a thread, at the fault time)."""

    name: str
    what: str
    inject: Callable[[Launcher], None]
    completes: bool  # the flight is expected to complete (else: to abort and land)
    options: dict = field(default_factory=dict)


@dataclass
class Outcome:
    """What one run of a fault did (times on the flight clock, s; m; m/s)."""

    fault: str
    what: str
    completed: bool
    aborted: str
    actions: list[str]
    time_to_action_s: float
    worst_climb_m: float
    worst_impact_m_s: float
    collisions: int
    closest_m: float
    on_floor: bool
    log_readable: bool
    left_running: list[str]
    socket_dir_left: bool
    t_fault_s: float = math.nan
    run_dir: str = ""
    events: list = field(default_factory=list, repr=False)


def measure(fault: Fault, run_dir: Path, t_fault: float, completed: bool, aborted: str,
            left: list[str], socket_left: bool) -> Outcome:  # fmt: skip
    """The outcome of a run from its flight log."""
    try:
        log = read_flight_log(run_dir)
        readable = True
    except FlightLogError:
        return Outcome(fault.name, fault.what, completed, aborted, [], math.nan, math.nan,
                       math.nan, -1, math.nan, False, False, left, socket_left, t_fault,
                       str(run_dir))  # fmt: skip
    tracks = outcome.truth(log)
    events = log.events()
    t0 = t_fault if math.isfinite(t_fault) else 0.0
    after = [e for e in events if e.t_s >= t0 and e.kind.startswith(ACTING)]
    actions = []
    for e in after:
        label = _label(e)
        if label not in actions:
            actions.append(label)
    floors = {v: float(x[0, 2]) for v, (_, x) in tracks.items()}
    return Outcome(
        fault.name, fault.what, completed, aborted, actions[:6],
        after[0].t_s - t0 if after else math.nan,
        outcome.worst_climb(tracks, t0) if tracks else math.nan,
        outcome.worst_impact_speed(tracks, floors) if tracks else math.nan,
        sum(1 for e in events if e.kind == "collision"),
        outcome.closest_approach(tracks) if tracks else math.nan,
        outcome.on_the_floor(tracks, floors) if tracks else False,
        readable, left, socket_left, t_fault, str(run_dir), events,
    )  # fmt: skip


def _label(event) -> str:
    if event.kind == "phase":
        return "phase " + event.detail.split(":")[0]
    if event.kind.startswith("verdict_"):
        return f"supervisor {event.kind[8:]}"
    return f"{event.source} {event.kind} {event.vehicle}".rstrip()


def table(rows: list[Outcome]) -> str:
    head = (f"{'fault':24s} {'done':>5s} {'to act s':>8s} {'climb m':>7s} {'impact m/s':>10s} "
            f"{'coll':>4s} {'closest m':>9s} {'floor':>5s} {'left':>4s}  actions")  # fmt: skip
    lines = [head]
    for r in rows:
        left = "yes" if r.left_running or r.socket_dir_left else "no"
        lines.append(
            f"{r.fault:24s} {'yes' if r.completed else 'no':>5s} {r.time_to_action_s:8.2f} "
            f"{r.worst_climb_m:7.2f} {r.worst_impact_m_s:10.2f} {r.collisions:4d} "
            f"{r.closest_m:9.2f} {'yes' if r.on_floor else 'no':>5s} {left:>4s}  "
            + (
                "; ".join(r.actions)
                if math.isfinite(r.t_fault_s)
                else f"NEVER INJECTED (the flight ended first: {r.aborted}); figures since t = 0"
            )
        )
    return "\n".join(lines)
