"""The supervisor process: the minimum rules (groundstation.safety.rules) -> Verdict.

Every ``verdict_period_s`` it judges the newest valid state of each vehicle (one conflated
subscriber per vehicle) and the heartbeats of every process of the graph, and publishes a
Verdict valid for ``verdict_valid_s``; radio and controller processes act on it (and on its
absence). Level changes are events (logged and published).
"""

from __future__ import annotations

from groundstation.bus import topics
from groundstation.messages import Heartbeat, VehicleState, Verdict
from groundstation.processes.common import ProcessContext, main_of
from groundstation.processes.graph import supervised
from groundstation.safety import rules


def main(ctx: ProcessContext) -> None:
    cfg = ctx.config
    vehicles = cfg.vehicle_names
    processes = supervised(cfg)
    states = {
        v: ctx.bus.subscriber(topics.exact("state", v), conflate=True, expect=VehicleState)
        for v in vehicles
    }
    beats = ctx.bus.subscriber(topics.stream_prefix("heartbeat"), expect=Heartbeat)
    memory = rules.Memory()
    level, reasons = "", ()
    period = cfg.supervisor.verdict_period_s
    ctx.ready()
    t_next = ctx.clock.now()
    while ctx.running:
        ctx.clock.sleep_until(t_next)
        now = ctx.clock.now()
        for sub in states.values():
            msg = sub.recv()
            if msg is not None:
                memory = rules.remember_state(memory, msg)
        for msg in beats.drain():
            memory = rules.remember_heartbeat(memory, msg, now)
        judgement = rules.judge(cfg.supervisor, vehicles, processes, memory, now)
        ctx.pub.publish(
            Verdict(
                t_s=now,
                seq=ctx.pub.seq(),
                level=judgement.level,
                reasons=judgement.reasons,
                valid_for_s=cfg.supervisor.verdict_valid_s,
            )
        )
        if judgement.level != level or (judgement.level != "ok" and judgement.reasons != reasons):
            ctx.event(f"verdict_{judgement.level}", "", "; ".join(judgement.reasons))
            level, reasons = judgement.level, judgement.reasons
        ctx.heartbeat()
        t_next = max(t_next + period, now)


if __name__ == "__main__":
    main_of("supervisor", main)
