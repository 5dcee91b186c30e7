"""A controller process: one vehicle's controller at its radio's command rate.

Every tick of an absolute-deadline loop (ticks at k / rate on the flight clock, shared by the
vehicles of a radio) reads the newest states (one conflated subscriber per vehicle), the
newest verdict and flight phase, decides the mode (groundstation.sequence.control_mode),
runs the controller when tracking or descending, and publishes a Command for the radio
process. It logs every tick's timing (period, compute time, cumulative late ticks, age of
the state at publication) and reference, and streams the newest TimingStats every
TIMING_PERIOD_S; ControlDiagnostics and References go out every VIEW_PERIOD_S for the viewer.

Failsafes, enforced here every tick: a STOP verdict cuts; no fresh verdict, or a launcher that
fell silent, in the air means the configured failsafe (land: a controlled descent from where
the vehicle is, with its own controller; cut: zero thrust); the vehicle's own state older
than ``OWN_STALE_FACTOR x mocap_stale_s`` means cut (a descent needs a state). A descent or
cut, once started, holds until the flight ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation import compose
from groundstation.bus import topics
from groundstation.control.reference import ReferenceTable
from groundstation.messages import (
    Command,
    ControlDiagnostics,
    FlightPhase,
    Reference,
    TimingStats,
    VehicleState,
    Verdict,
)
from groundstation.processes.common import ProcessContext, main_of
from groundstation.sequence import DescentReference, control_mode, on_floor

OWN_STALE_FACTOR = 1.5
NEIGHBOUR_STALE_S = 0.5
PHASE_STALE_S = 1.0
VIEW_PERIOD_S = 0.05
TIMING_PERIOD_S = 0.02
GRID_S = 0.002
DEADLINE_MARGIN_MS = 0.3
BUDGET_FRACTION = 0.8
_STATUS = {"ok": "ok", "late_fallback": "fallback_plan", "fallback_plan": "fallback_plan"}


def state_vector(msg: VehicleState) -> np.ndarray:
    """The controller's 10-state [p, v, q xyzw] of a VehicleState."""
    return np.array((*msg.position_m, *msg.velocity_m_s, *msg.quaternion_xyzw))


@dataclass(frozen=True)
class Tick:
    """What one tick decided: the command (None: send nothing), the mode, diagnostics."""

    mode: str
    thrust_n: float = 0.0
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    status: str = "ok"
    output: object = None
    reference_now: np.ndarray | None = None
    send: bool = True


class VehicleLoop:
    """The per-tick logic of one vehicle, without sockets or clocks (time comes in)."""

    def __init__(self, controller, reference, floor_z_m: float, failsafe: str, own_stale_s):
        self.controller = controller
        self.reference = reference
        self.floor_z_m = floor_z_m
        self.failsafe = failsafe
        self.own_stale_s = own_stale_s
        self.state = controller.initial_state()
        self.latched: str = ""
        self.descent: DescentReference | None = None
        s = controller.settings
        self.offsets = s.step_s * np.arange(s.horizon_steps + 1)

    def tick(
        self,
        t_s: float,
        own: VehicleState | None,
        neighbours: list[VehicleState],
        phase: FlightPhase | None,
        phase_fresh: bool,
        verdict: str | None,
        deadline_ms: float = math.inf,
    ) -> Tick:
        name = phase.phase if phase is not None else None
        mode = control_mode(name, phase_fresh, verdict, self.failsafe)
        if mode in ("idle", "zero"):
            self.latched, self.descent = "", None
        elif self.latched == "cut" or (self.latched == "descend" and mode == "track"):
            mode = self.latched
        if mode == "idle":
            return Tick("idle", send=False)
        if mode in ("zero", "cut"):
            self.latched = "cut" if mode == "cut" else ""
            return Tick(mode, status="ok" if mode == "zero" else "failsafe")
        if own is None or t_s - own.t_s > self.own_stale_s:
            self.latched = "cut"
            return Tick("cut", status="failsafe")
        x = state_vector(own)
        if mode == "descend":
            self.latched = "descend"
            if self.descent is None:
                self.descent = DescentReference(x[:3].copy(), self.floor_z_m, t_s)
            ref = self.descent.sample(t_s + self.offsets)
            landed = on_floor(own.position_m, own.velocity_m_s, self.floor_z_m)
            if t_s > self.descent.t0_s + self.descent.duration_s + 2.0 or (
                landed and t_s > self.descent.t0_s + 0.5
            ):
                self.latched = "cut"
                return Tick("cut", status="failsafe", reference_now=ref[0])
        else:
            ref = self.reference.sample(t_s - phase.reference_start_t_s + self.offsets)
        others = [state_vector(n) for n in neighbours]
        self.state, out = self.controller.step(
            self.state, x, others, t_s, ref, deadline_ms=deadline_ms, measured_t_s=own.t_s
        )
        status = _STATUS.get(out.status, "hover") if mode == "track" else "failsafe"
        u = out.u
        return Tick(mode, float(u[0]), (float(u[1]), float(u[2]), float(u[3])), status, out, ref[0])


class Inputs:
    """The newest states, verdict and phase, each from its own conflated subscriber."""

    def __init__(self, ctx: ProcessContext, vehicle: str) -> None:
        self.vehicle = vehicle
        self.subs = {
            v: ctx.bus.subscriber(topics.exact("state", v), conflate=True, expect=VehicleState)
            for v in ctx.config.vehicle_names
        }
        self.verdict_sub = ctx.bus.subscriber(
            topics.exact("verdict"), conflate=True, expect=Verdict
        )
        self.phase_sub = ctx.bus.subscriber(
            topics.exact("phase"), conflate=True, expect=FlightPhase
        )
        self.states: dict[str, VehicleState] = {}
        self.verdict: Verdict | None = None
        self.phase: FlightPhase | None = None
        self.phase_heard_s = -math.inf

    def read(self, now: float) -> None:
        for v, sub in self.subs.items():
            msg = sub.recv()
            if msg is not None and msg.valid:
                self.states[v] = msg
        msg = self.verdict_sub.recv()
        if msg is not None:
            self.verdict = msg
        msg = self.phase_sub.recv()
        if msg is not None:
            self.phase, self.phase_heard_s = msg, now

    def verdict_level(self, now: float) -> str | None:
        v = self.verdict
        return v.level if v is not None and now - v.t_s <= v.valid_for_s else None

    def neighbours(self, now: float) -> list[VehicleState]:
        return [
            s for v, s in self.states.items()
            if v != self.vehicle and now - s.t_s <= NEIGHBOUR_STALE_S
        ]  # fmt: skip


def main(ctx: ProcessContext) -> None:
    cfg, vehicle = ctx.config, ctx.args.target
    if vehicle not in cfg.vehicles:
        raise ValueError(f"--target must name a vehicle of the config, got {vehicle!r}")
    period = compose.command_period_s(cfg, vehicle)
    ctx.heartbeat("starting", force=True)
    controller = compose.build_controller(cfg, vehicle)
    reference = ReferenceTable.of(compose.references(cfg)[vehicle], dt=GRID_S)
    # measured while the rest of the graph starts, so pessimistic: a warning, not a refusal;
    # the flight's late ticks are the real measure
    p95 = compose.warm_solve_p95(controller, period)
    budget = f"warm solve p95 {p95:.2f} ms of a {period * 1e3:.2f} ms period"
    if p95 > BUDGET_FRACTION * period * 1e3:
        ctx.event("solver_budget_warning", vehicle, budget + ": expect late ticks")
    else:
        ctx.event("solver_budget", vehicle, budget)
    stale = OWN_STALE_FACTOR * cfg.supervisor.mocap_stale_s
    loop = VehicleLoop(
        controller, reference, cfg.vehicles[vehicle].pad_m[2], cfg.supervisor.failsafe, stale
    )
    inputs = Inputs(ctx, vehicle)
    ctx.ready()
    ticker = Ticker(period, ctx.clock.now())
    last_view = last_timing = -math.inf
    while ctx.running:
        ctx.clock.sleep_until(ticker.next_s)
        t_start = ctx.clock.now()
        ticker.start(t_start)
        inputs.read(t_start)
        own = inputs.states.get(vehicle)
        deadline_ms = (ticker.deadline_s - t_start) * 1e3 - DEADLINE_MARGIN_MS
        tick = loop.tick(
            t_start,
            own,
            inputs.neighbours(t_start),
            inputs.phase,
            t_start - inputs.phase_heard_s <= PHASE_STALE_S,
            inputs.verdict_level(t_start),
            deadline_ms,
        )
        state_t = own.t_s if own is not None else t_start
        if tick.send:
            ctx.pub.publish(
                Command(
                    t_s=t_start,
                    seq=ctx.pub.seq(),
                    vehicle=vehicle,
                    thrust_n=max(tick.thrust_n, 0.0),
                    body_rates_rad_s=tick.rates,
                    status=tick.status,
                    state_t_s=state_t,
                )
            )
        t_done = ctx.clock.now()
        ticker.finish(t_done)
        if tick.send:
            publish = t_start - last_timing >= TIMING_PERIOD_S
            last_timing = t_start if publish else last_timing
            _timing(ctx, vehicle, ticker, t_start, t_done, state_t, tick, publish)
        if tick.reference_now is not None and tick.mode == "track" and ticker.ticks % 4 == 0:
            ctx.log.append_reference(
                t_start, vehicle, tick.reference_now[:3], tick.reference_now[3:]
            )
        if t_start - last_view >= VIEW_PERIOD_S and tick.output is not None:
            last_view = t_start
            _view(ctx, vehicle, t_start, tick)
        ctx.heartbeat("flying" if tick.mode in ("track", "descend") else "ready")


class Ticker:
    """Absolute deadlines at k x period; counts late ticks (command after the next tick's
    time) and ticks skipped after a stall (counted late too)."""

    def __init__(self, period_s: float, now_s: float) -> None:
        self.period_s = period_s
        self.next_s = math.ceil(now_s / period_s) * period_s
        self.tick_s = self.next_s
        self.late = 0
        self.ticks = 0
        self.last_start_s = math.nan
        self.period_ms = 0.0

    @property
    def deadline_s(self) -> float:
        return self.tick_s + self.period_s

    def start(self, now_s: float) -> None:
        skipped = math.floor((now_s - self.next_s) / self.period_s)
        if skipped > 0:
            self.late += skipped
            self.next_s += skipped * self.period_s
        self.tick_s = self.next_s
        if not math.isnan(self.last_start_s):
            self.period_ms = (now_s - self.last_start_s) * 1e3
        self.last_start_s = now_s
        self.ticks += 1

    def finish(self, now_s: float) -> None:
        if now_s > self.deadline_s:
            self.late += 1
        self.next_s = self.tick_s + self.period_s


def _timing(ctx, vehicle, ticker, t_start, t_done, state_t, tick, publish: bool) -> None:
    """Log every tick's timing; publish it when ``publish`` (TIMING_PERIOD_S apart)."""
    compute_ms = (t_done - t_start) * 1e3
    age_ms = (t_done - state_t) * 1e3 if tick.mode in ("track", "descend") else math.nan
    status = tick.output.status if tick.output is not None else tick.mode
    ctx.log.append_timing(
        t_start, vehicle, compute_ms, ticker.period_ms, ticker.late, age_ms, status
    )
    if not publish:
        return
    ctx.pub.publish(
        TimingStats(
            t_s=t_start,
            seq=ctx.pub.seq(),
            process=ctx.name,
            vehicle=vehicle,
            period_ms=ticker.period_ms,
            solve_ms=compute_ms,
            late_ticks=ticker.late,
            mocap_to_command_ms=age_ms,
            status=status,
        )
    )


def _view(ctx, vehicle, t_s, tick) -> None:
    out = tick.output
    plan = out.plan.states[:, :3].ravel() if out.plan is not None else ()
    ctx.pub.publish(
        ControlDiagnostics(
            t_s=t_s,
            seq=ctx.pub.seq(),
            vehicle=vehicle,
            a_model_m_s2=np.asarray(out.a_model, dtype=float),
            a_sigma_m_s2=np.asarray(out.a_sigma, dtype=float),
            plan_positions_m=plan,
            solve_ms=out.solve_ms,
            status=out.status,
        )
    )
    ref = tick.reference_now
    ctx.pub.publish(
        Reference(
            t_s=t_s, seq=ctx.pub.seq(), vehicle=vehicle, position_m=ref[:3],
            velocity_m_s=ref[3:], yaw_rad=0.0,
        )
    )  # fmt: skip


if __name__ == "__main__":
    main_of("controller", main)
