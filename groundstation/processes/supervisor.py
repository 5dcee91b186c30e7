"""The supervisor process: the rules (groundstation.safety.rules) -> a Verdict per period.

Every ``verdict_period_s`` it drains what arrived on the bus, feeds it through the pure
``remember_*`` functions, judges, and publishes a Verdict valid for ``verdict_valid_s``
with the team level and one action per vehicle; controllers and link processes act on it
(and on its absence). It reads:

- ``state/<v>`` (every state, not only the newest: the tumble and geofence timers need the
  history), ``heartbeat/<p>``, ``link/<v>`` (ack ratio, latency, battery and thrust: the
  hover-thrust watch compares it with the modelled interaction of ``diag/<v>``),
  ``mocap_health``, ``timing/<controller>/<v>`` and ``diag/<v>`` (controller status), and
  ``event/<p>`` for ``vehicle_cut`` events of other processes (latched like its own cuts);
- from normal (not conflating) subscribers drained each period: a malformed frame is counted
  and dropped (zmq_bus.Subscriber) and never displaces the good frame before it, as it would
  on a conflating socket that keeps only the newest frame.

An event is logged and published when the level changes or a rule starts or stops tripping
(not when only a figure in a reason changes), and when a vehicle is cut (latched).
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.bus import topics
from groundstation.messages import (
    ControlDiagnostics,
    FlightEvent,
    Heartbeat,
    LinkStats,
    MocapHealth,
    TimingStats,
    VehicleState,
    Verdict,
)
from groundstation.processes.common import ProcessContext, main_of
from groundstation.processes.graph import process_graph, supervised
from groundstation.safety import hover_watch, rules
from models import params

GRAVITY_M_S2 = params.environment().gravity_m_s2

STREAMS = ("state", "heartbeat", "link", "mocap_health", "timing", "diag", "event")
CUT_EVENT = "vehicle_cut"
"""The FlightEvent kind of a cut: the supervisor publishes it, and latches any process's
(a link process that cuts a vehicle on its own), so the vehicle stays cut alone and the
vehicles below it land."""


@dataclass(frozen=True)
class TimingSources:
    """Whose TimingStats count: the controller processes (statuses, late ticks) and the link
    processes with their standbys (a command's time from its tick to the radio driver)."""

    controllers: frozenset[str]
    links: frozenset[str]


def team_of(cfg) -> tuple[rules.Team, TimingSources]:
    """The judged team and the processes whose timing counts."""
    rates = {v: cfg.radios[cfg.radio_of(v)].command_rate_hz for v in cfg.vehicle_names}
    graph = process_graph(cfg)
    sources = TimingSources(
        frozenset(s.name for s in graph if s.module == "groundstation.processes.controller"),
        frozenset(s.name for s in graph if s.module == "groundstation.processes.link"),
    )
    return rules.Team(cfg.vehicle_names, supervised(cfg), rates), sources


def take(memory, msg, now: float, cfg, team: rules.Team, sources: TimingSources) -> rules.Memory:
    """``memory`` after one message from the bus."""
    sup = cfg.supervisor
    if isinstance(msg, VehicleState):
        if msg.vehicle in team.vehicles:
            return rules.remember_state(memory, msg, now, sup)
    elif isinstance(msg, Heartbeat):
        return rules.remember_heartbeat(memory, msg, now)
    elif isinstance(msg, LinkStats):
        if msg.vehicle in team.vehicles:
            memory = rules.remember_link(memory, msg, now, sup)
            mass = cfg.vehicles[msg.vehicle].mass_kg
            return hover_watch.remember_thrust(memory, msg, now, sup, mass, GRAVITY_M_S2)
    elif isinstance(msg, MocapHealth):
        return rules.remember_health(memory, msg, now)
    elif isinstance(msg, FlightEvent):
        if msg.kind == CUT_EVENT and msg.vehicle in team.vehicles:
            return rules.remember_cuts(memory, {msg.vehicle: f"{msg.source}: {msg.detail}"})
    elif isinstance(msg, TimingStats) and msg.process in sources.links:
        if msg.vehicle in team.vehicles:
            return rules.remember_to_radio(memory, msg, sup.controller_window_s)
    elif isinstance(msg, TimingStats | ControlDiagnostics):
        ours = isinstance(msg, ControlDiagnostics) or msg.process in sources.controllers
        if ours and msg.vehicle in team.vehicles:
            memory = rules.remember_controller(memory, msg, now, sup.controller_window_s)
            if isinstance(msg, ControlDiagnostics):
                memory = hover_watch.remember_model(memory, msg.vehicle, msg.a_model_m_s2[2])
            return memory
    return memory


def main(ctx: ProcessContext) -> None:
    cfg = ctx.config
    team, sources = team_of(cfg)
    sub = ctx.bus.subscriber(*(topics.stream_prefix(s) for s in STREAMS))
    memory = rules.Memory()
    level, keys = "", frozenset()
    period = cfg.supervisor.verdict_period_s
    ctx.ready()
    t_next = ctx.clock.now()
    while ctx.running:
        ctx.clock.sleep_until(t_next)
        arrived = sub.drain()
        now = ctx.clock.now()  # after the drain: what arrived is not "from the future"
        for msg in arrived:
            memory = take(memory, msg, now, cfg, team, sources)
        j = rules.judge(cfg.supervisor, team, memory, now)
        ctx.pub.publish(
            Verdict(
                t_s=now,
                seq=ctx.pub.seq(),
                level=j.level,
                reasons=j.reasons,
                valid_for_s=cfg.supervisor.verdict_valid_s,
                vehicles=j.vehicles,
                actions=j.actions,
            )
        )
        for vehicle, why in j.cut.items():
            ctx.event(CUT_EVENT, vehicle, why)
        memory = rules.remember_cuts(memory, j.cut)
        if j.level != level or j.keys != keys:
            acts = ", ".join(f"{v} {a}" for v, a in zip(j.vehicles, j.actions, strict=True))
            ctx.event(f"verdict_{j.level}", "", "; ".join(j.reasons) + f" [{acts}]")
            level, keys = j.level, j.keys
        ctx.heartbeat()
        t_next = max(t_next + period, now)


if __name__ == "__main__":
    main_of("supervisor", main)
