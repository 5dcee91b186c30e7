"""The launcher's children: start each process of the graph, watch it, restart the stateless
ones once, stop them all by pid within a bounded time, and read their CPU time.

A child's death is seen at once: :meth:`Children.wait` sleeps on the children's pidfds
(Linux; a plain sleep elsewhere), so the launcher restarts a dead link process within a few
milliseconds instead of at its next 20 ms loop."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from groundstation.processes.common import ProcessArgs
from groundstation.processes.graph import ProcessSpec

MAX_RESTARTS = 1
REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Child:
    spec: ProcessSpec
    popen: subprocess.Popen
    output: Path
    exit_code: int | None = None
    restarts: int = 0


class Children:
    """Processes started as ``python -m <spec.module> <args_of(spec).argv()>``, their output
    in ``<run_dir>/<name>.out``; ``report(kind, detail)`` is told of exits and restarts."""

    def __init__(
        self,
        run_dir: Path,
        args_of: Callable[[ProcessSpec], ProcessArgs],
        report: Callable[[str, str], None],
        restart_delay_s: float = 0.0,
    ) -> None:
        """``restart_delay_s`` holds a restart back (tests of a slow restart use it)."""
        self.run_dir = run_dir
        self.args_of = args_of
        self.report = report
        self.restart_delay_s = restart_delay_s
        self.by_name: dict[str, Child] = {}
        self._pidfds: dict[int, str] = {}
        self._pending: list[tuple[float, ProcessSpec]] = []

    def spawn(self, spec: ProcessSpec, resume: bool = False) -> None:
        """Start ``spec``'s process; ``resume``: it restarts mid-flight (``--resume``)."""
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT), env.get("PYTHONPATH")]))
        out = self.run_dir / f"{spec.name}.out"
        with out.open("ab") as fh:
            popen = subprocess.Popen(
                [sys.executable, "-m", spec.module, *self._args(spec, resume).argv()],
                stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                cwd=REPO_ROOT, env=env,
            )  # fmt: skip
        old = self.by_name.get(spec.name)
        self.by_name[spec.name] = Child(spec, popen, out, restarts=old.restarts + 1 if old else 0)
        if hasattr(os, "pidfd_open"):
            with contextlib.suppress(OSError):
                self._pidfds[os.pidfd_open(popen.pid)] = spec.name

    def wait(self, timeout_s: float) -> None:
        """Sleep up to ``timeout_s`` [s], waking at once when a child exits."""
        if timeout_s <= 0.0:
            return
        if not self._pidfds:
            time.sleep(timeout_s)
            return
        ready, _, _ = select.select(list(self._pidfds), [], [], timeout_s)
        for fd in ready:
            self._pidfds.pop(fd, None)
            os.close(fd)

    def _args(self, spec: ProcessSpec, resume: bool) -> ProcessArgs:
        """A restarted process that has a hot standby (a link process, the bus, mocap) comes back
        as the new standby (the old standby has taken over by then); anything else
        restarted resumes the flight, a link process without a standby too."""
        args = self.args_of(spec)
        if spec.standby or (resume and self._has_standby(spec)):
            return dataclasses.replace(args, standby=True)
        return dataclasses.replace(args, resume=True) if resume else args

    def _has_standby(self, spec: ProcessSpec) -> bool:
        return any(c.spec.standby and (c.spec.module, c.spec.target) == (spec.module, spec.target)
                   for c in self.by_name.values())  # fmt: skip

    def pid(self, name: str) -> int:
        return self.by_name[name].popen.pid

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        os.kill(self.pid(name), sig)

    def poll(self, restart: bool) -> str:
        """The reason to abort if a child exited since the last poll ("" if none). With
        ``restart``, a restartable child (bus, radio, mocap: no state of their own) is started
        again, once: a radio that stays dead leaves its vehicles holding their last thrust
        until the firmware's 2 s watchdog."""
        reason = ""
        for name, child in list(self.by_name.items()):
            if child.exit_code is not None or child.popen.poll() is None:
                continue
            child.exit_code = child.popen.returncode
            why = self.last_error(name)
            self.report("process_exit", f"{name} exited with code {child.exit_code} {why}")
            if child.spec.critical:
                reason = reason or f"process {name} exited (code {child.exit_code}) {why}".strip()
            if restart and child.spec.restartable and child.restarts < MAX_RESTARTS:
                self._pending.append((time.monotonic() + self.restart_delay_s, child.spec))
        now = time.monotonic()
        for due in [p for p in self._pending if p[0] <= now]:
            self._pending.remove(due)
            self.spawn(due[1], resume=True)
            self.report("process_restart", f"{due[1].name} started again")
        return reason

    def last_error(self, name: str) -> str:
        """The last exception line the child printed ("" if none)."""
        child = self.by_name.get(name)
        try:
            lines = child.output.read_text(errors="replace").splitlines()[-40:] if child else []
        except OSError:
            return ""
        errors = [ln.strip() for ln in lines if "Error" in ln.split(":", 1)[0]]
        return errors[-1][:300] if errors else ""

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time [s] each running child has used so far (Linux /proc; empty elsewhere)."""
        out = {}
        tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        for name, child in self.by_name.items():
            try:
                fields = Path(f"/proc/{child.popen.pid}/stat").read_text().rsplit(")", 1)[1]
                utime, stime = fields.split()[11:13]
                out[name] = (int(utime) + int(stime)) / tick
            except (OSError, ValueError, IndexError):
                continue
        return out

    def stop(self, timeout_s: float) -> dict[str, int]:
        """SIGTERM every child still running (last started first), SIGKILL what is left after
        ``timeout_s``; returns the exit codes."""
        for child in reversed(list(self.by_name.values())):
            if child.popen.poll() is None:
                child.popen.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for child in self.by_name.values():
            try:
                child.popen.wait(max(deadline - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                child.popen.kill()
                child.popen.wait(2.0)
        for fd in self._pidfds:
            os.close(fd)
        self._pidfds.clear()
        return {n: c.popen.returncode for n, c in self.by_name.items()}
