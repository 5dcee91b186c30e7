"""Hot standbys: a second, fully started process that takes over the moment the active one
dies, through a lock file in the run's socket directory.

The active process holds ``<socket dir>/<name>.lock`` (``fcntl.flock``) for as long as it
lives; the kernel releases the lock of a dead process at once (SIGKILL included), so its
standby, polling the lock every ``POLL_S``, holds it within that poll and goes on from
there (binding the bus's sockets, taking the radio). A standby never takes a free lock
first: it waits until it has seen the lock held, so two processes started together do not
race for the active role.
"""

from __future__ import annotations

import fcntl
import time
from pathlib import Path
from typing import IO

from groundstation.bus.zmq_bus import private_endpoint
from groundstation.processes.common import ProcessContext

POLL_S = 0.02
"""How often a hot standby tries the lock [s]."""


def hold_the_lock(ctx: ProcessContext, name: str) -> tuple[IO, bool]:
    """Hold ``<socket dir>/<name>.lock``: at once for the active process, or, for a
    standby (``--standby``), the moment the process that holds it dies. Returns (the lock
    file, kept open for the process's life; whether this process waited: then it takes over
    a flight in progress). A standby reports ready while it waits."""
    path = Path(private_endpoint(ctx.config.bus, ctx.args.ipc_dir, f"{name}.lock")[6:])
    lock = path.open("a")
    waited = False
    while ctx.running:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not waited:
                ctx.ready()
            waited = True
        else:
            if waited or not ctx.args.standby:
                return lock, waited
            fcntl.flock(lock, fcntl.LOCK_UN)  # a standby never takes the lock first
        ctx.heartbeat()
        time.sleep(POLL_S)
    return lock, waited
