"""Hot standbys: a second, fully started process that takes over the moment the active one
dies, through a lock file in the run's socket directory.

The active process holds ``<socket dir>/<name>.lock`` (``fcntl.flock``) for as long as it
lives; the kernel releases the lock of a dead process at once (SIGKILL included) and wakes
the standby blocked on it in a thread of its own, so the standby holds it within a
scheduling delay and goes on from there (binding the bus's sockets, taking the radio).
While it waits it only sends its heartbeats: a standby that polled the lock every 20 ms
cost 0.7-1.1 CPU seconds per 30 s flight, on a machine the dry-run already fills. A standby
never takes a free lock first: it waits until it has seen the lock held, so two processes
started together do not race for the active role.

A **hung** active process (SIGSTOP, a deadlock) keeps its lock. So the standby also watches
the active's sign of life, the stamp its main loop writes on every pass (``<name>.alive``,
groundstation.processes.liveness; :meth:`ProcessContext.heartbeat` writes it), every
``CHECK_S``; when the stamp is ``HANG_S`` old and the kernel shows the main thread neither
runnable nor using CPU (groundstation.safety.hang: hung, not starved), the standby kills the
active process (SIGKILL, after checking it is its sibling under the same launcher) and takes
the lock the kernel frees.
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from groundstation.bus.zmq_bus import private_endpoint
from groundstation.processes.common import ProcessContext
from groundstation.processes.liveness import ActiveStamp, Stamp, main_thread
from groundstation.safety.hang import HANG_S, QUIET_S, HangWatch, watch

POLL_S = 0.02
"""How often a process tries a lock it cannot block on [s]: an active process whose lock is
still held, a standby whose active process has not taken it yet."""
CHECK_S = 0.05
"""How often a standby looks at its active process's stamp (and sends its heartbeat) [s]."""


@dataclass
class HeldLock:
    """The lock file (held for the process's life) and the stamp its loop passes."""

    file: IO
    stamp: ActiveStamp | None  # None: stopped before it held the lock

    def loop_ended(self) -> None:
        """Disarm the stamp: what follows (closing a radio, a mocap client) may block for a
        while, and the standby must not read that as a hang."""
        if self.stamp is not None:
            self.stamp.close()

    def close(self) -> None:
        self.loop_ended()
        self.file.close()


def hold_the_lock(ctx: ProcessContext, name: str) -> tuple[HeldLock, bool]:
    """Hold ``<socket dir>/<name>.lock``: at once for the active process, or, for a
    standby (``--standby``), the moment the process that holds it dies (or is killed as
    hung). Returns (the held lock, kept for the process's life, whose stamp the context's
    heartbeats pass from ``ready`` on; whether this process waited: then it takes over a
    flight in progress). A standby reports ready while it waits."""
    path = Path(private_endpoint(ctx.config.bus, ctx.args.ipc_dir, f"{name}.lock")[6:])
    alive = path.with_suffix(".alive")
    lock = path.open("a")
    if not ctx.args.standby:
        waited = False
        while ctx.running and not _take(lock):
            waited = True
            ctx.heartbeat()
            time.sleep(POLL_S)
        return _held(ctx, lock, alive) if ctx.running else HeldLock(lock, None), waited
    while ctx.running and _take(lock):
        fcntl.flock(lock, fcntl.LOCK_UN)  # free: a standby never takes the lock first
        ctx.heartbeat()
        time.sleep(POLL_S)
    ctx.ready()
    held = threading.Event()

    def block() -> None:
        fcntl.flock(lock, fcntl.LOCK_EX)
        held.set()

    threading.Thread(target=block, name=f"{name}-standby", daemon=True).start()
    stamp, seen = Stamp(alive), HangWatch()
    try:
        while ctx.running and not held.wait(CHECK_S):
            ctx.heartbeat()
            seen = _kill_if_hung(ctx, name, stamp, seen)
    finally:
        stamp.close()
    return _held(ctx, lock, alive) if held.is_set() else HeldLock(lock, None), True


def _held(ctx: ProcessContext, lock: IO, alive: Path) -> HeldLock:
    held = HeldLock(lock, ActiveStamp(alive))
    ctx.liveness = held.stamp
    return held


def _kill_if_hung(ctx: ProcessContext, name: str, stamp: Stamp, seen: HangWatch) -> HangWatch:
    """One look at the active process (groundstation.safety.hang); SIGKILL if it is hung."""
    pid, t_s = stamp.read()
    now = time.monotonic()
    age = now - t_s if t_s > 0.0 and pid > 0 else math.inf
    cpu_ns, runnable, parent = main_thread(pid) if age >= HANG_S - QUIET_S else (None, False, None)
    if parent is not None and (pid == os.getpid() or parent != os.getppid()):
        cpu_ns = None  # not the lock holder beside this standby: never killed
    seen, hung = watch(seen, now, age, cpu_ns, runnable)
    if hung:
        why = f"{name} pid {pid}: its loop silent {age:.2f} s, its main thread idle; killed"
        ctx.event("standby_killed_hung", "", why)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        return HangWatch()
    return seen


def _take(lock: IO) -> bool:
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True
