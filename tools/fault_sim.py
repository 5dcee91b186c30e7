"""The fault matrix's rows that need no processes, for tools.fault_matrix: each fault injected
into the supervised simulation (groundstation.sim with groundstation.sim_faults) of the same
two-stack as the process rows, 1 s into the formation hold, and measured from its flight log
like them (tools.fault_outcome.measure). Names start with ``sim_``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from groundstation.config import load_config
from groundstation.sim import simulate
from groundstation.sim_faults import Fault as SimFault
from models.flightlog import read_flight_log
from tools.fault_outcome import CONFIG, CONFIGS, Fault, Outcome, measure

T_FAULT_S = 4.5  # 1 s into the hold: connect one verdict period, arm 0.5 s, take-off 3 s


def _row(name: str, what: str, *faults: SimFault) -> tuple[str, tuple[str, tuple]]:
    return name, (what, faults)


T = T_FAULT_S
SIM_FAULTS: dict[str, tuple[str, tuple[SimFault, ...]]] = dict(
    (
        _row("sim_mocap_dropout_0.2s", "mocap dropout 0.2 s", SimFault("mocap_dropout", T, 0.2)),
        _row("sim_mocap_dropout_2s", "mocap dropout 2 s", SimFault("mocap_dropout", T, 2.0)),
        _row("sim_occluded_top_1s", "top body (cf1) occluded 1 s",
             SimFault("occlusion", T, 1.0, "cf1")),
        _row("sim_occluded_bottom_1s", "bottom body (cf3) occluded 1 s",
             SimFault("occlusion", T, 1.0, "cf3")),
        _row("sim_loss_20pct_bottom", "20 % packet loss to cf3 for 2 s",
             SimFault("packet_loss", T, 2.0, "cf3", 0.2)),
        _row("sim_loss_100pct_bottom", "100 % packet loss to cf3 (link dead)",
             SimFault("packet_loss", T, 100.0, "cf3", 1.0)),
        _row("sim_loss_100pct_top", "100 % packet loss to cf1 (link dead)",
             SimFault("packet_loss", T, 100.0, "cf1", 1.0)),
        _row("sim_nan_top_0.5s", "cf1's controller on a NaN state 0.5 s",
             SimFault("nan", T, 0.5, "cf1")),
        _row("sim_overrun_bottom_0.5s", "cf3's solver over its deadline 0.5 s (3 periods)",
             SimFault("overrun", T, 0.5, "cf3", 3.0)),
        _row("sim_pose_glitch_50ms", "cf1's pose 0.5 m up for 50 ms",
             SimFault("pose_jump", T, 0.05, "cf1", 0.5)),
        _row("sim_pose_jump_1s", "cf1's pose 0.5 m up for 1 s",
             SimFault("pose_jump", T, 1.0, "cf1", 0.5)),
        _row("sim_swap_1s", "cf1 and cf3 bodies swapped 1 s",
             SimFault("swap", T, 1.0, "cf1", other="cf3")),
        _row("sim_tumble_top", "cf1 tumbled (0.01 N m for 0.15 s)",
             SimFault("tumble", T, 0.15, "cf1", 0.01)),
        _row("sim_stall_bottom_1s", "cf3's controller stopped 1 s (sends nothing)",
             SimFault("stall", T, 1.0, "cf3")),
        _row("sim_tumble_bottom", "cf3 tumbled (0.01 N m for 0.15 s)",
             SimFault("tumble", T, 0.15, "cf3", 0.01)),
    )
)  # fmt: skip


def run_sim_fault(name: str, run_root: Path, seed: int = 1) -> Outcome:
    """Fly the simulated flight with fault ``name`` (plant and sensor noise from ``seed``)
    and measure it."""
    what, faults = SIM_FAULTS[name]
    run_dir = Path(tempfile.mkdtemp(prefix=f"{name}-seed{seed}-", dir=run_root))
    simulate(load_config(CONFIGS / CONFIG), seed=seed, log_dir=run_dir, faults=faults)
    phases = [e.detail for e in read_flight_log(run_dir).events() if e.kind == "phase"]
    aborted = next((p.split(": ", 1)[1] for p in phases if "-> abort" in p), "")
    completed = not aborted and bool(phases) and phases[-1].startswith("disarm -> done")
    fault = Fault(name, what, lambda launcher: None, completed)
    return measure(fault, run_dir, T_FAULT_S, completed, aborted, [], False)
