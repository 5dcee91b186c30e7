"""A radio process: one radio (Crazyradio or mock) and the vehicles it carries.

It waits on its vehicles' Command topics (one conflated subscriber each: a command that is
already superseded is never sent) and sends each command as soon as it arrives, encoded in
firmware units with the vehicle's thrust calibration (drivers.radio.setpoint), through the
RadioLink the registry builds from config. It logs every setpoint it sent (``commands``
stream, ``t_s`` = when it left this process, ``state_t_s`` = the mocap time stamp of the
state it was computed from) and streams the newest command's TimingStats every
TIMING_PERIOD_S: ``mocap_to_command_ms`` is the full latency from the mocap frame's time stamp
to the command leaving the radio process, ``solve_ms`` the time from the controller's tick
to here.

It enforces the verdict heartbeat at the link, whatever the controllers do: a STOP verdict,
or (with ``failsafe = "cut"``) no fresh verdict, sends zero thrust. A controller that falls
silent for CONTROLLER_TIMEOUT_S while its vehicle has thrust gets its vehicle cut (zero
thrust at the command rate for CUT_REPEAT_S; the firmware holds the last setpoint before
that, and would level the vehicle only after 0.5 s).
"""

from __future__ import annotations

import math

import zmq

from drivers import registry
from drivers.radio.setpoint import Setpoint, encode_setpoint
from groundstation.bus import topics
from groundstation.messages import Command, LinkStats, TimingStats, Verdict
from groundstation.processes.common import ProcessContext, main_of

CONTROLLER_TIMEOUT_S = 0.25
STATS_PERIOD_S = 0.1
TIMING_PERIOD_S = 0.02
CONNECT_TIMEOUT_S = 10.0
CUT_REPEAT_S = 0.5
ZERO = Setpoint(0.0, 0.0, 0.0, 0)


class LinkGuard:
    """Per-vehicle bookkeeping of what the link last sent, and when."""

    def __init__(self, vehicles, period_s: float, failsafe: str) -> None:
        self.period_s = period_s
        self.failsafe = failsafe
        self.last_command_s = dict.fromkeys(vehicles, -math.inf)
        self.last_sent_s = dict.fromkeys(vehicles, -math.inf)
        # A radio that (re)starts does not know what its vehicles hold: until a command arrives
        # it treats them as thrusting, so that a slow re-subscription after a restart ends in
        # zero thrust after CONTROLLER_TIMEOUT_S, not in the firmware holding the last thrust
        # for its 2 s watchdog.
        self.thrust_on = dict.fromkeys(vehicles, True)
        self.period_ms = dict.fromkeys(vehicles, 0.0)
        self.late = dict.fromkeys(vehicles, 0)
        self.cut_until_s = dict.fromkeys(vehicles, -math.inf)
        self.last_timing_s = dict.fromkeys(vehicles, -math.inf)

    def override(self, verdict: str | None) -> bool:
        """True when the verdict says zero thrust regardless of the controllers."""
        return verdict == "stop" or (verdict is None and self.failsafe == "cut")

    def silent(self, vehicle: str, now: float) -> str:
        """Is the controller silent: "start" when a vehicle with thrust has had no command for
        CONTROLLER_TIMEOUT_S, "repeat" for CUT_REPEAT_S after that (so that a lost zero-thrust
        packet is repeated), else ""."""
        if now - self.last_command_s[vehicle] <= CONTROLLER_TIMEOUT_S:
            return ""
        if self.thrust_on[vehicle]:
            self.cut_until_s[vehicle] = now + CUT_REPEAT_S
            self.thrust_on[vehicle] = False
            return "start"
        return "repeat" if now < self.cut_until_s[vehicle] else ""

    def sent(self, vehicle: str, now: float, thrust_counts: int, command_t_s: float) -> None:
        prev = self.last_sent_s[vehicle]
        self.period_ms[vehicle] = (now - prev) * 1e3 if math.isfinite(prev) else 0.0
        self.last_sent_s[vehicle] = now
        if now - command_t_s > self.period_s:
            self.late[vehicle] += 1


def main(ctx: ProcessContext) -> None:
    cfg, radio = ctx.config, ctx.args.target
    if radio not in cfg.radios:
        raise ValueError(f"--target must name a radio of the config, got {radio!r}")
    vehicles = cfg.vehicles_on(radio)
    period = 1.0 / cfg.radios[radio].command_rate_hz
    calibration = {v: cfg.vehicles[v].thrust for v in vehicles}
    link = registry.radio_link(cfg, radio, registry.EdgeContext(ctx.bus, ctx.pub, ctx.clock))
    link.connect(CONNECT_TIMEOUT_S)
    subs = {
        v: ctx.bus.subscriber(topics.exact("command", v), conflate=True, expect=Command)
        for v in vehicles
    }
    verdict_sub = ctx.bus.subscriber(topics.exact("verdict"), conflate=True, expect=Verdict)
    poller = zmq.Poller()
    poller.register(verdict_sub.socket, zmq.POLLIN)
    owner = {}
    for v, sub in subs.items():
        poller.register(sub.socket, zmq.POLLIN)
        owner[sub.socket] = v
    guard = LinkGuard(vehicles, period, cfg.supervisor.failsafe)
    verdict: Verdict | None = None
    last_stats = -math.inf
    ctx.ready()
    try:
        while ctx.running:
            ready = dict(poller.poll(timeout=period * 1e3))
            now = ctx.clock.now()
            if verdict_sub.socket in ready:
                verdict = verdict_sub.recv() or verdict
            level = verdict.level if verdict and now - verdict.t_s <= verdict.valid_for_s else None
            for sock in ready:
                v = owner.get(sock)
                if v is None:
                    continue
                cmd = subs[v].recv()
                if cmd is not None:
                    guard.last_command_s[v] = now
                    _send(ctx, link, guard, cmd, calibration[v], guard.override(level), radio)
            for v in vehicles:
                silent = guard.silent(v, now)
                if silent == "start" or (silent and now - guard.last_sent_s[v] >= period):
                    _cut(ctx, link, guard, v, now, silent == "start")
            if now - last_stats >= STATS_PERIOD_S:
                last_stats = now
                _stats(ctx, link, radio, vehicles, now)
            ctx.heartbeat()
    finally:
        link.close()


def _send(ctx, link, guard, cmd: Command, cal, override: bool, radio: str) -> None:
    if override:
        sp, status, thrust, rates = ZERO, "failsafe", 0.0, (0.0, 0.0, 0.0)
    else:
        sp = encode_setpoint(cmd.thrust_n, cmd.body_rates_rad_s, cal)
        status, thrust, rates = cmd.status, cmd.thrust_n, cmd.body_rates_rad_s
    link.send_setpoint(cmd.vehicle, sp)
    now = ctx.clock.now()
    guard.sent(cmd.vehicle, now, sp.thrust, cmd.t_s)
    guard.thrust_on[cmd.vehicle] = sp.thrust > 0
    ctx.log.append_command(now, cmd.vehicle, thrust, rates, status, cmd.state_t_s)
    if now - guard.last_timing_s[cmd.vehicle] < TIMING_PERIOD_S:
        return
    guard.last_timing_s[cmd.vehicle] = now
    ctx.pub.publish(
        TimingStats(
            t_s=now,
            seq=ctx.pub.seq(),
            process=radio,
            vehicle=cmd.vehicle,
            period_ms=guard.period_ms[cmd.vehicle],
            solve_ms=max((now - cmd.t_s) * 1e3, 0.0),
            late_ticks=guard.late[cmd.vehicle],
            mocap_to_command_ms=max((now - cmd.state_t_s) * 1e3, 0.0),
            status=status,
        )
    )


def _cut(ctx, link, guard, vehicle: str, now: float, first: bool) -> None:
    link.send_setpoint(vehicle, ZERO)
    guard.sent(vehicle, now, 0, now)
    ctx.log.append_command(now, vehicle, 0.0, (0.0, 0.0, 0.0), "failsafe", math.nan)
    if first:
        ctx.event(
            "controller_silent", vehicle, f"no command for {CONTROLLER_TIMEOUT_S} s: motors cut"
        )


def _stats(ctx, link, radio: str, vehicles, now: float) -> None:
    for v in vehicles:
        c = link.stats(v)
        ctx.pub.publish(
            LinkStats(
                t_s=now, seq=ctx.pub.seq(), radio=radio, vehicle=v, sent=c.sent,
                acked=c.acked, lost=c.lost, latency_ms=c.latency_ms,
            )
        )  # fmt: skip


if __name__ == "__main__":
    main_of("radio", main)
