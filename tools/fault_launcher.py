"""The launcher's own death, for the fault matrix (tools/fault_matrix.py): the dry-run runs
as a command, is SIGKILLed 1 s into the formation hold, and every process it started must
notice (its parent is gone), send its last stop and exit within EXIT_BOUND_S."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tools.fault_outcome import CONFIG, CONFIGS, INJECT_AFTER_S, Fault, Outcome, measure

LAUNCHER_KILL = "kill_launcher"
EXIT_BOUND_S = 10.0
FAULT = Fault(LAUNCHER_KILL, "launcher SIGKILL", lambda launcher: None, False)


def _until(predicate, timeout_s: float, step_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(step_s)
    return predicate()


def _children_of_run(run_dir: Path) -> dict[int, tuple[str, str]]:
    """pid -> (process name, socket directory) of every live process of the run."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        args = [a.decode(errors="replace") for a in argv]
        if str(run_dir) in args and "--name" in args and state != "Z":
            ipc = args[args.index("--ipc-dir") + 1] if "--ipc-dir" in args else ""
            out[int(entry.name)] = (args[args.index("--name") + 1], ipc)
    return out


def _in_hold(root: Path) -> Path | None:
    for events in root.glob("*/events.launcher.csv"):
        if "-> formation_hold" in events.read_text(errors="replace"):
            return events.parent
    return None


def run_launcher_kill(run_root: Path) -> Outcome:
    """Run the dry-run command, SIGKILL it in the hold, and measure what is left."""
    parent = Path(run_root) / LAUNCHER_KILL
    parent.mkdir(parents=True, exist_ok=True)
    root = Path(tempfile.mkdtemp(prefix="run-", dir=parent))  # the earlier runs' are in hold too
    cmd = [sys.executable, "-m", "groundstation", "dry-run", str(CONFIGS / CONFIG),
           "--run-root", str(root), "--viewer", "off"]  # fmt: skip
    with (root / "launcher.out").open("w") as out:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=out)
    try:
        run_dir = _until(lambda: _in_hold(root), 180.0, 0.2)
        if run_dir is None:
            raise RuntimeError(f"the dry-run never reached the hold (see {root}/launcher.out)")
        time.sleep(INJECT_AFTER_S)
        epoch = json.loads((run_dir / "meta.json").read_text())["clock_epoch_monotonic_s"]
        children = _children_of_run(run_dir)
        sockets = {Path(ipc) for _, ipc in children.values() if ipc}
        if not sockets:
            raise RuntimeError(f"no process of {run_dir} names its socket directory")
        t_fault = time.monotonic() - epoch
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        _until(lambda: not _children_of_run(run_dir), EXIT_BOUND_S)
        left = sorted(name for name, _ in _children_of_run(run_dir).values())
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for pid in _children_of_run(run_dir):  # never leave them behind, whatever the test says
        os.kill(pid, signal.SIGKILL)
    return measure(FAULT, run_dir, t_fault, False, "launcher killed", left,
                   any(d.exists() for d in sockets))  # fmt: skip
