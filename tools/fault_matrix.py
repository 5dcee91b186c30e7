"""The fault matrix in the dry-run: each fault injected into a short flight of the process
graph on loopback, and what the ground station did about it.

    python -m tools.fault_matrix [--only NAME ...] [--runs N] [--json]

Every fault runs in a two-stack flight (tests/processes/configs/kill_istack.toml: cf1 above
cf3, a fake Crazyradio each, 200 Hz) and is injected 1 s into the formation hold, from a
thread (the launcher's loop goes on). Per run the table gives: the actions seen after the
fault (the first event kinds of the supervisor, the link processes and the launcher), the
time from the fault to the first of them, the worst climb of a vehicle above its height at
the fault, the worst downward speed at touchdown, the plant's collision events and the
closest approach of two vehicle centres over the whole flight, whether everyone ended on the
floor (or the flight completed), and whether a process or the socket directory was left
behind. With ``--json`` the last line is one JSON object: ``{"runs": [row, ...]}``.
The launcher's own death runs the dry-run as a command (``python -m groundstation dry-run``)
and kills it (:mod:`tools.fault_launcher`). The rows named ``sim_*`` need no processes: the
same flight in the supervised simulation with the fault injected at its edge
(:mod:`tools.fault_sim`; ``--sim`` runs only those, ``--processes`` only the others).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from groundstation.bus import topics
from groundstation.bus.zmq_bus import Bus
from groundstation.launch import Launcher, LaunchOptions
from groundstation.messages import VehicleState
from tools.fault_launcher import LAUNCHER_KILL, run_launcher_kill
from tools.fault_outcome import CONFIG, CONFIGS, INJECT_AFTER_S, Fault, Outcome, measure, table
from tools.fault_sim import SIM_FAULTS, run_sim_fault

FUZZ_FRAMES = 10_000


def kill(name: str, sig: int = signal.SIGKILL) -> Callable[[Launcher], None]:
    return lambda launcher: launcher.kill(name, sig)


def pause(name: str, seconds: float) -> Callable[[Launcher], None]:
    """SIGSTOP ``name`` for ``seconds``, then SIGCONT."""

    def run(launcher: Launcher) -> None:
        launcher.kill(name, signal.SIGSTOP)
        time.sleep(seconds)
        with contextlib.suppress(ProcessLookupError):  # its standby may have killed it
            launcher.kill(name, signal.SIGCONT)

    return run


def hostile_bus(launcher: Launcher) -> None:
    """A local peer on the bus: FUZZ_FRAMES random frames on every topic the team reads,
    real state frames replayed (captured, then sent again later, out of order), and states
    of cf1 stamped 5 s in the future at z = 5 m (refused and counted, never kept)."""
    import numpy as np

    rogue = Bus(launcher.bus.where)
    try:
        spy = rogue.subscriber(topics.exact("state", "cf1"))
        raw = spy.socket
        pub = rogue.publisher()
        time.sleep(0.3)  # let both connections come up
        captured, deadline = [], time.monotonic() + 2.0
        while len(captured) < 50 and time.monotonic() < deadline:
            if raw.poll(100):
                captured.append(raw.recv())
        rng = np.random.default_rng(0)
        heads = [b"state/cf1 ", b"state/cf3 ", b"verdict ", b"phase ", b"heartbeat/supervisor "]
        for k in range(FUZZ_FRAMES):
            pub.send_raw(heads[k % len(heads)] + rng.bytes(int(rng.integers(0, 120))))
            if k % 500 == 0:
                time.sleep(0.002)
        for data in reversed(captured):  # replayed, newest first
            pub.send_raw(data)
        now = launcher.clock.now()
        for k in range(20):
            pub.publish(_future_state(now + 5.0, k))
            time.sleep(0.01)
        time.sleep(0.2)
    finally:
        rogue.close()


def _future_state(t_s: float, seq: int) -> VehicleState:
    return VehicleState(t_s=t_s, seq=seq, vehicle="cf1", source="mocap",
                        position_m=(0.0, 0.0, 5.0), velocity_m_s=(0.0, 0.0, 0.0),
                        quaternion_xyzw=(0.0, 0.0, 0.0, 1.0), body_rates_rad_s=(0.0, 0.0, 0.0),
                        valid=True)  # fmt: skip


def viewer_and_hostile_bus(launcher: Launcher) -> None:
    launcher.kill("viewer")
    hostile_bus(launcher)


FAULTS: dict[str, Fault] = {
    f.name: f
    for f in (
        Fault("hostile_bus_viewer_kill", "viewer SIGKILL; 10^4 fuzz frames, replayed and "
              "future-stamped states from a local peer", viewer_and_hostile_bus, True,
              {"viewer_mode": "save"}),
        Fault("kill_supervisor", "supervisor SIGKILL", kill("supervisor"), False),
        Fault("kill_bus", "bus SIGKILL (restarted)", kill("bus"), False),
        Fault("kill_plant", "plant SIGKILL (the simulated world is gone)", kill("plant"), False),
        Fault("stop_controller_1s", "SIGSTOP of the bottom vehicle's controller for 1 s",
              pause("ctl-radio_b", 1.0), False),
        Fault("mocap_dropout_0.2s", "mocap dropout 0.2 s (SIGSTOP)", pause("mocap", 0.2), False),
        Fault("stop_mocap_2s", "mocap hung 2 s (SIGSTOP): its standby kills it",
              pause("mocap", 2.0), False),
        Fault("stop_bus_2s", "bus hung 2 s (SIGSTOP): its standby kills it", pause("bus", 2.0),
              False),
        Fault("stop_link_2s", "the bottom vehicle's link process hung 2 s (SIGSTOP)",
              pause("link-radio_b", 2.0), False),
        Fault("kill_link", "the bottom vehicle's link process SIGKILL", kill("link-radio_b"),
              False),
        Fault("kill_controller", "the top vehicle's controller SIGKILL", kill("ctl-radio_a"),
              False),
        Fault("kill_mocap", "mocap SIGKILL (restarted)", kill("mocap"), False),
    )
}  # fmt: skip


def run_fault(fault: Fault, run_root: Path) -> Outcome:
    """Fly one flight with ``fault`` injected INJECT_AFTER_S into the formation hold."""
    injected: dict[str, float] = {}

    def later(launcher: Launcher) -> None:
        time.sleep(INJECT_AFTER_S)
        injected["t_s"] = launcher.clock.now()
        fault.inject(launcher)

    def on_phase(phase: str, launcher: Launcher) -> None:
        if phase == "formation_hold" and not injected:
            injected["pending"] = 1.0
            threading.Thread(target=later, args=(launcher,), daemon=True).start()

    options = {"connect_timeout_s": 90.0, **fault.options}
    launcher = Launcher(LaunchOptions(CONFIGS / CONFIG, run_root=run_root, on_phase=on_phase,
                                      **options))  # fmt: skip
    socket_dir = launcher.ipc_dir
    report = launcher.run()
    launcher.shutdown()
    left = [n for n, c in launcher.children.items() if c.popen.poll() is None]
    socket_left = socket_dir is not None and socket_dir.exists()
    t_fault = injected.get("t_s", math.nan)
    return measure(fault, report.run_dir, t_fault, report.completed, report.aborted, left,
                   socket_left)  # fmt: skip


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="*", default=None, help=f"faults to run: {', '.join(FAULTS)}"
                   ", kill_launcher, and the sim_* rows of tools.fault_sim")  # fmt: skip
    p.add_argument("--sim", action="store_true", help="only the simulated rows")
    p.add_argument("--processes", action="store_true", help="only the process rows")
    p.add_argument("--runs", type=int, default=1, help="runs of each fault")
    p.add_argument("--run-root", type=Path, default=None, help="where the flight logs go")
    p.add_argument("--json", action="store_true", help="end with one JSON line")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    processes, simulated = [*FAULTS, LAUNCHER_KILL], list(SIM_FAULTS)
    every = ([] if args.sim else processes) + ([] if args.processes else simulated)
    names = args.only or every
    unknown = [n for n in names if n not in processes + simulated]
    if unknown:
        print(f"unknown fault {unknown[0]!r}; known: {', '.join(processes + simulated)}",
              file=sys.stderr)  # fmt: skip
        return 2
    root = args.run_root or Path(tempfile.mkdtemp(prefix="fault-matrix-"))
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for run in range(args.runs):
        for name in names:
            if name == LAUNCHER_KILL:
                row = run_launcher_kill(root)
            elif name in SIM_FAULTS:
                row = run_sim_fault(name, root, seed=1 + run)  # each run its own noise
            else:
                row = run_fault(FAULTS[name], root)
            rows.append(row)
            print(table([row]).splitlines()[1], flush=True)
    print(table(rows))
    print(f"flight logs: {root}")
    if args.json:
        print(json.dumps({"runs": [{k: v for k, v in asdict(r).items() if k != "events"}
                                   for r in rows]}))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
