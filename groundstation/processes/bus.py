"""The bus process: runs the XSUB/XPUB forwarder every other process connects to.

With ``[bus.curve]`` in the config it is the CURVE server (it needs the server secret key)
and admits only clients holding the client key.
"""

from __future__ import annotations

import time

from groundstation.bus.zmq_bus import Forwarder
from groundstation.processes.common import ProcessContext, main_of


def main(ctx: ProcessContext) -> None:
    forwarder = Forwarder(ctx.address, ctx.curve)
    forwarder.start()
    try:
        ctx.ready()
        while ctx.running and forwarder.alive:
            time.sleep(0.05)
            ctx.heartbeat()
    finally:
        forwarder.stop()


if __name__ == "__main__":
    main_of("bus", main, curve_server=True)
