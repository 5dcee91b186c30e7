"""A controller process: the controllers of every vehicle of one radio, in one loop at its rate.

Every tick of an absolute-deadline loop (groundstation.loop.ticker) it reads the newest valid
state of every vehicle of the team, the newest verdict and flight phase once, steps the
radio's :class:`~groundstation.loop.radio_loop.RadioLoop` (one MPC solve per vehicle, in
sequence) and hands the tick's commands, as one CommandBatch, to the radio's link process on
a socket of their own (PUSH -> PULL, newest batch only: no forwarder between a solve and its
packet). The link process owns the radio, the failsafes that must survive this process and
the emergency stop; when this process dies, stalls or sends nothing for a vehicle, the link
process flies that vehicle down itself.

A solver error never ends the loop (the controller falls back to the previous plan or hover;
the statuses are counted in the timing log). Per tick it logs each vehicle's timing (flushed
every LOG_FLUSH_S, off the tick) and streams TimingStats every TIMING_PERIOD_S;
ControlDiagnostics and References go out every VIEW_PERIOD_S for the viewer.
"""

from __future__ import annotations

import math

import numpy as np
import zmq

from groundstation import codec, compose
from groundstation.bus.zmq_bus import RECONNECT_IVL_MS, private_endpoint
from groundstation.control.reference import ReferenceTable
from groundstation.control.warmup import warm_solve_p95
from groundstation.loop.radio_loop import RadioLoop
from groundstation.loop.ticker import Ticker
from groundstation.loop.vehicle_loop import OWN_STALE_FACTOR, VehicleLoop
from groundstation.messages import (
    CommandBatch,
    ControlDiagnostics,
    Reference,
    TimingStats,
)
from groundstation.processes.common import ProcessContext, main_of
from groundstation.processes.team_view import TeamView

VIEW_PERIOD_S = 0.05
TIMING_PERIOD_S = 0.1

LOG_FLUSH_S = 0.1
GRID_S = 0.002
DEADLINE_MARGIN_MS = 0.3
BUDGET_FRACTION = 0.8


def link_endpoint(ctx: ProcessContext, radio: str) -> str:
    """Where the link process of ``radio`` takes its commands."""
    return private_endpoint(ctx.config.bus, ctx.args.ipc_dir, f"cmd-{radio}")


def build_loops(cfg, radio: str) -> dict[str, VehicleLoop]:
    """The vehicle loops of ``radio`` (controllers built and compiled here)."""
    refs = compose.references(cfg)
    stale = OWN_STALE_FACTOR * cfg.supervisor.mocap_stale_s
    loops = {}
    for v in cfg.vehicles_on(radio):
        ref = refs[v]
        loops[v] = VehicleLoop(
            compose.build_controller(cfg, v), ReferenceTable.of(ref, dt=GRID_S),
            cfg.vehicles[v].pad_m[2], cfg.supervisor.failsafe, stale,
            leave_xy=np.asarray(ref.pad[:2]) - np.asarray(ref.start[:2]), rehearse=True,
        )  # fmt: skip
    return loops


def batch_of(radio: str, seq: int, t_s: float, deadline_s: float, commands) -> CommandBatch:
    """The commands of one tick (vehicles whose loop sends nothing are left out)."""
    sent = [c for c in commands if c.tick.send]
    return CommandBatch(
        t_s=t_s, seq=seq, radio=radio, vehicles=tuple(c.vehicle for c in sent),
        thrust_n=tuple(max(c.tick.thrust_n, 0.0) for c in sent),
        body_rates_rad_s=tuple(r for c in sent for r in c.tick.rates),
        hover_thrust_n=tuple(c.tick.hover_thrust_n if math.isfinite(c.tick.hover_thrust_n)
                             else 0.0 for c in sent),
        status=tuple(c.tick.status for c in sent), modes=tuple(c.tick.mode for c in sent),
        state_t_s=tuple(c.state_t_s if math.isfinite(c.state_t_s) else 0.0 for c in sent),
        deadline_s=deadline_s,
    )  # fmt: skip


def main(ctx: ProcessContext) -> None:
    cfg, radio = ctx.config, ctx.args.target
    if radio not in cfg.radios:
        raise ValueError(f"--target must name a radio of the config, got {radio!r}")
    period = 1.0 / cfg.radios[radio].command_rate_hz
    ctx.heartbeat("starting", force=True)
    loops = build_loops(cfg, radio)
    for v, loop in loops.items():
        # measured while the rest of the graph starts, so pessimistic: a warning, not a
        # refusal; the flight's late ticks are the real measure
        p95 = warm_solve_p95(loop.controller, period)
        share = period * 1e3 / len(loops)
        budget = f"warm solve p95 {p95:.2f} ms of a {share:.2f} ms share of the period"
        kind = "solver_budget_warning" if p95 > BUDGET_FRACTION * share else "solver_budget"
        ctx.event(kind, v, budget)
    team = RadioLoop(loops)
    inputs = TeamView(ctx.bus, cfg.vehicle_names)
    link = ctx.bus.context.socket(zmq.PUSH)
    link.setsockopt(zmq.CONFLATE, 1)
    link.linger = 0
    link.reconnect_ivl = RECONNECT_IVL_MS  # a link process's standby binds it at once
    link.connect(link_endpoint(ctx, radio))
    ctx.log.flush_every_s = LOG_FLUSH_S
    ctx.ready()
    ticker = Ticker(period, ctx.clock.now())
    last_view = last_timing = -math.inf
    try:
        while ctx.running:
            ctx.clock.sleep_until(ticker.next_s)
            t_start = ctx.clock.now()
            ticker.start(t_start)
            inputs.read(t_start)
            deadline = ticker.deadline_s

            def budget_ms(deadline=deadline):
                return (deadline - ctx.clock.now()) * 1e3 - DEADLINE_MARGIN_MS

            commands = team.tick(
                t_start, inputs.observations, inputs.phase_view(t_start),
                lambda v, now=t_start: inputs.action_for(v, now), budget_ms,
            )  # fmt: skip
            batch = batch_of(radio, ctx.pub.seq(), t_start, deadline, commands)
            if batch.vehicles:
                try:
                    link.send(codec.encode(batch), zmq.NOBLOCK)
                except zmq.Again:
                    ctx.event("link_busy", "", "command batch not taken by the link process")
            t_done = ctx.clock.now()
            ticker.finish(t_done)
            publish = t_start - last_timing >= TIMING_PERIOD_S
            last_timing = t_start if publish else last_timing
            view = t_start - last_view >= VIEW_PERIOD_S
            last_view = t_start if view else last_view
            for c in commands:
                if c.tick.send or c.tick.rehearsed:
                    _timing(ctx, c, ticker, t_start, t_done, publish)
                if view and c.tick.output is not None:
                    _view(ctx, c.vehicle, t_start, c.tick)
            flying = any(c.tick.mode in ("track", "hold", "descend") for c in commands)
            ctx.heartbeat("flying" if flying else "ready")
    finally:
        link.close()


def _timing(ctx, c, ticker, t_start, t_done, publish: bool) -> None:
    """Log every tick's timing; publish it when ``publish`` (TIMING_PERIOD_S apart)."""
    tick = c.tick
    compute_ms = (t_done - t_start) * 1e3
    age_ms = (t_done - c.state_t_s) * 1e3 if math.isfinite(c.state_t_s) else math.nan
    status = tick.output.status if tick.output is not None else tick.mode
    ctx.log.append_timing(t_start, c.vehicle, compute_ms, ticker.period_ms, ticker.late,
                          age_ms, status)  # fmt: skip
    if publish:
        ctx.pub.publish(TimingStats(
            t_s=t_start, seq=ctx.pub.seq(), process=ctx.name, vehicle=c.vehicle,
            period_ms=ticker.period_ms, solve_ms=compute_ms, late_ticks=ticker.late,
            mocap_to_command_ms=age_ms if math.isfinite(age_ms) else 0.0, status=status,
        ))  # fmt: skip


def _view(ctx, vehicle, t_s, tick) -> None:
    out = tick.output
    plan = out.plan.states[:, :3].ravel() if out.plan is not None else ()
    ctx.pub.publish(ControlDiagnostics(
        t_s=t_s, seq=ctx.pub.seq(), vehicle=vehicle,
        a_model_m_s2=np.asarray(out.a_model, dtype=float),
        a_sigma_m_s2=np.asarray(out.a_sigma, dtype=float),
        plan_positions_m=plan, solve_ms=out.solve_ms, status=out.status,
    ))  # fmt: skip
    if tick.reference_now is not None:
        ref = tick.reference_now
        ctx.pub.publish(Reference(
            t_s=t_s, seq=ctx.pub.seq(), vehicle=vehicle, position_m=ref[:3],
            velocity_m_s=ref[3:], yaw_rad=0.0,
        ))  # fmt: skip


if __name__ == "__main__":
    main_of("controller", main)
