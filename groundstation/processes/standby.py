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
"""

from __future__ import annotations

import fcntl
import threading
import time
from pathlib import Path
from typing import IO

from groundstation.bus.zmq_bus import private_endpoint
from groundstation.processes.common import HEARTBEAT_PERIOD_S, ProcessContext

POLL_S = 0.02
"""How often a process tries a lock it cannot block on [s]: an active process whose lock is
still held, a standby whose active process has not taken it yet."""


def hold_the_lock(ctx: ProcessContext, name: str) -> tuple[IO, bool]:
    """Hold ``<socket dir>/<name>.lock``: at once for the active process, or, for a
    standby (``--standby``), the moment the process that holds it dies. Returns (the lock
    file, kept open for the process's life; whether this process waited: then it takes over
    a flight in progress). A standby reports ready while it waits."""
    path = Path(private_endpoint(ctx.config.bus, ctx.args.ipc_dir, f"{name}.lock")[6:])
    lock = path.open("a")
    if not ctx.args.standby:
        waited = False
        while ctx.running and not _take(lock):
            waited = True
            ctx.heartbeat()
            time.sleep(POLL_S)
        return lock, waited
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
    while ctx.running and not held.wait(HEARTBEAT_PERIOD_S):
        ctx.heartbeat()
    return lock, True


def _take(lock: IO) -> bool:
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True
