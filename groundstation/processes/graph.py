"""Which processes a flight setup runs: the one list the launcher and the supervisor share.

Per flight: the bus forwarder, the mock plant (when the mocap source is the mock, i.e. the
world is simulated), the mocap process, the supervisor, and per radio two processes, as the
design card has it: ``ctl-<radio>`` runs the controllers of every vehicle on that radio in one
loop at the radio's rate, and ``link-<radio>`` (no solver) owns the radio, the failsafes that
must survive a controller crash and the emergency stop; the controller hands its commands to
the link process on a socket of their own; beside each link process a hot standby waits to
take its radio the moment it dies, beside the bus one to bind the bus's endpoints and beside
the mocap process one to open the motion capture; each standby kills its active process
when that hangs (groundstation.processes.standby). Then the viewer (unless
``viewer.mode = "off"``).

Scheduling (once a process is ready; before that it only has niceness ``REALTIME_NICE``,
so that building controllers does not starve the machine): with ``--realtime`` every process
on the path from mocap to the radio, the simulated world and the supervisor run SCHED_FIFO
where the system allows it (else they keep the niceness). When the machine is saturated the
more important one wins: the plant (the physical world) > supervisor > link processes >
launcher > bus, mocap > controllers. The viewer gets nothing special.
"""

from __future__ import annotations

from dataclasses import dataclass

LAUNCHER = "launcher"
REALTIME_NICE = -10
CONTROLLER_PRIORITY = 50
REALTIME_PRIORITY = 51
SUPERVISOR_PRIORITY = 53
PLANT_PRIORITY = 55
LAUNCHER_PRIORITY = 52
SUPERVISOR_NICE = -5


@dataclass(frozen=True)
class ProcessSpec:
    """``module`` runs it (python -m); ``target`` is its vehicle or radio; ``critical``: the
    supervisor lands the team when it falls silent; ``restartable``: it keeps no state, so
    the launcher starts it again if it dies in flight."""

    name: str
    module: str
    target: str = ""
    critical: bool = True
    nice: int = 0
    realtime: int = 0
    restartable: bool = False
    standby: bool = False


LINK_PRIORITY = 54
BUS_STANDBY = "bus-standby"
MOCAP_STANDBY = "mocap-standby"


def controller_name(radio: str) -> str:
    """The controller process of ``radio``."""
    return f"ctl-{radio}"


def link_name(radio: str) -> str:
    """The link process of ``radio``."""
    return f"link-{radio}"


def standby_name(radio: str) -> str:
    """The hot standby of ``radio``'s link process."""
    return f"link-{radio}-standby"


def process_graph(config, standby: bool = True) -> list[ProcessSpec]:
    """Every process of the flight, in start order (the bus first); ``standby``: a hot
    standby beside the bus, the mocap process and each link process."""
    rt = {"nice": REALTIME_NICE, "realtime": REALTIME_PRIORITY}
    specs = [ProcessSpec("bus", "groundstation.processes.bus", restartable=True, **rt)]
    if standby:
        specs.append(ProcessSpec(BUS_STANDBY, "groundstation.processes.bus", critical=False,
                                 restartable=True, standby=True, **rt))  # fmt: skip
    if config.mocap.source == "mock":
        specs.append(
            ProcessSpec("plant", "groundstation.processes.plant", nice=-10, realtime=PLANT_PRIORITY)
        )
    specs.append(ProcessSpec("mocap", "groundstation.processes.mocap", restartable=True, **rt))
    if standby:
        specs.append(ProcessSpec(MOCAP_STANDBY, "groundstation.processes.mocap", critical=False,
                                 restartable=True, standby=True, **rt))  # fmt: skip
    specs += [
        ProcessSpec(
            "supervisor",
            "groundstation.processes.supervisor",
            nice=SUPERVISOR_NICE,
            realtime=SUPERVISOR_PRIORITY,
        ),  # fmt: skip
    ]
    for r in config.radios:
        specs.append(
            ProcessSpec(
                link_name(r),
                "groundstation.processes.link",
                r,
                restartable=True,
                nice=REALTIME_NICE,
                realtime=LINK_PRIORITY,
            )
        )
        if standby:
            specs.append(
                ProcessSpec(
                    standby_name(r),
                    "groundstation.processes.link",
                    r,
                    critical=False,
                    restartable=True,
                    nice=REALTIME_NICE,
                    realtime=LINK_PRIORITY,
                    standby=True,
                )
            )
        specs.append(ProcessSpec(controller_name(r), "groundstation.processes.controller", r,
                                 nice=REALTIME_NICE, realtime=CONTROLLER_PRIORITY))  # fmt: skip
    if config.viewer.mode != "off":
        specs.append(ProcessSpec("viewer", "groundstation.processes.viewer", critical=False))
    return specs


def supervised(config) -> dict[str, bool]:
    """Process name -> critical, for the supervisor's heartbeat rule (itself and the bus
    excluded: without them no verdict reaches anyone, which every radio process enforces)."""
    out = {s.name: s.critical for s in process_graph(config) if s.name not in ("bus", "supervisor")}
    out[LAUNCHER] = True
    return out
