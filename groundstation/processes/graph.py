"""Which processes a flight setup runs: the one list the launcher and the supervisor share.

Per flight: the bus forwarder, the mock plant (when the mocap source is the mock, i.e. the
world is simulated), the mocap process, the supervisor, one controller per vehicle
(``ctl-<vehicle>``), one radio process per radio (named as the radio), and the viewer (unless
``viewer.mode = "off"``). Controllers run in processes of their own, not inside the radio
process, because one solve takes about 1 ms and a radio carrying two vehicles at 400 Hz
would need 80-100 % of one core for them in one process (docs/runtime.md, "Why a
controller process per vehicle").

``nice`` is the scheduling priority the launcher asks for: the processes on the path from
mocap to the radio (and the simulated world) get ``REALTIME_NICE`` so that other work on the
machine cannot starve them; the supervisor a little less; the viewer none.
"""

from __future__ import annotations

from dataclasses import dataclass

LAUNCHER = "launcher"
REALTIME_NICE = -10
SUPERVISOR_NICE = -5


@dataclass(frozen=True)
class ProcessSpec:
    """``module`` runs it (python -m); ``target`` is its vehicle or radio; ``critical``: the
    supervisor lands the team when it falls silent."""

    name: str
    module: str
    target: str = ""
    critical: bool = True
    nice: int = 0


def controller_name(vehicle: str) -> str:
    return f"ctl-{vehicle}"


def process_graph(config) -> list[ProcessSpec]:
    """Every process of the flight, in start order (the bus first)."""
    rt = REALTIME_NICE
    specs = [ProcessSpec("bus", "groundstation.processes.bus", nice=rt)]
    if config.mocap.source == "mock":
        specs.append(ProcessSpec("plant", "groundstation.processes.plant", nice=rt))
    specs += [
        ProcessSpec("mocap", "groundstation.processes.mocap", nice=rt),
        ProcessSpec("supervisor", "groundstation.processes.supervisor", nice=SUPERVISOR_NICE),
    ]
    specs += [
        ProcessSpec(controller_name(v), "groundstation.processes.controller", v, nice=rt)
        for v in config.vehicle_names
    ]
    specs += [ProcessSpec(r, "groundstation.processes.radio", r, nice=rt) for r in config.radios]
    if config.viewer.mode != "off":
        specs.append(ProcessSpec("viewer", "groundstation.processes.viewer", critical=False))
    return specs


def supervised(config) -> dict[str, bool]:
    """Process name -> critical, for the supervisor's heartbeat rule (itself and the bus
    excluded: without them no verdict reaches anyone, which every radio process enforces)."""
    out = {s.name: s.critical for s in process_graph(config) if s.name not in ("bus", "supervisor")}
    out[LAUNCHER] = True
    return out
