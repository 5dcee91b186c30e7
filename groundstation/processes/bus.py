"""The bus process: runs the XSUB/XPUB forwarder every other process connects to.

With ``[bus.curve]`` in the config it is the CURVE server (it needs the server secret key)
and admits only clients holding the client key.

A hot standby (``bus-standby``, groundstation.processes.standby) waits beside it, fully
started, blocked on the bus's lock: when the active bus dies it binds the endpoints at once,
and every client reconnects within ``RECONNECT_IVL_MS`` (groundstation.bus.zmq_bus), while
the launcher starts a new standby. A bus started again from nothing takes about
0.5 s to import and load its config, and the states reached the link processes again
0.94 s after a kill: past their 0.6 s blind window, so the bottom vehicle of a stack was cut.
"""

from __future__ import annotations

import time

from groundstation.bus.zmq_bus import Forwarder
from groundstation.processes.common import ProcessContext, main_of
from groundstation.processes.standby import hold_the_lock


def main(ctx: ProcessContext) -> None:
    lock, took_over = hold_the_lock(ctx, "bus")
    if not ctx.running:
        return
    forwarder = Forwarder(ctx.address, ctx.curve)
    forwarder.start()
    try:
        if took_over:
            ctx.event("standby_took_over", "", f"{ctx.name} took the bus")
        ctx.ready()
        while ctx.running and forwarder.alive:
            time.sleep(0.05)
            ctx.heartbeat()
    finally:
        lock.loop_ended()
        forwarder.stop()
        lock.close()


if __name__ == "__main__":
    main_of("bus", main, curve_server=True)
