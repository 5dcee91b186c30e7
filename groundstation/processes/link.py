"""A link process: one radio (a Crazyradio through cflib, or the fake dongle in a dry-run).

Small and hard to kill: no solver, no casadi. It binds the private command socket its
controller process pushes CommandBatches to (the newest batch only), owns the RadioLink the
registry builds from config, and owns what must survive a controller crash
(:class:`groundstation.loop.link_guard.LinkGuard`): per-vehicle latched cuts, its own guided
descent when a controller falls silent (it reads the team's states from the bus for that),
a blind descent when no state comes, the cut on the supervisor's action, and the emergency
stop; with ``[radios.<name>] takeover = "high_level_land"`` the guided descent's last part,
the landing, is handed to each vehicle's onboard high-level commander instead. Each command
it hands to the link is logged (``commands`` stream: ``t_s`` = handed to the link,
``tick_t_s`` = the control tick that made it, ``state_t_s`` = the state it used).

Each radio has a hot standby link process besides the active one (``link-<radio>-standby``):
fully imported, it waits on the radio's lock (groundstation.processes.standby) and takes the
radio the moment the active one dies, streaming at once (``--resume``), while the launcher
starts a new standby.

On SIGTERM, or when the launcher is gone, it sends every vehicle zero thrust (and, where the
link has it, the firmware's emergency stop when the vehicle was in the air) before closing.
"""

from __future__ import annotations

import contextlib
import math
from typing import get_args

import zmq
import zmq.utils.monitor

from drivers import registry
from drivers.radio.base import LinkError
from drivers.radio.setpoint import Setpoint, encode_setpoint
from groundstation import codec
from groundstation.bus.subscriber import wait_readable
from groundstation.bus.zmq_bus import private_endpoint
from groundstation.loop.link_guard import GRAVITY_M_S2, LANDED, GuardSettings, LinkGuard, Sent
from groundstation.messages import (
    Command,
    CommandBatch,
    CommandStatus,
    LinkStats,
    TimingStats,
)
from groundstation.processes.common import ProcessContext, main_of
from groundstation.processes.standby import hold_the_lock
from groundstation.processes.team_view import TeamView

STATS_PERIOD_S = 0.1
TIMING_PERIOD_S = 0.1
"""How often the link publishes, per vehicle, its setpoints' timing and the command it sent
(the one the vehicle got, the guard's included: the viewer's thrust plot) [s]."""
COMMAND_STATUS = frozenset(get_args(CommandStatus))
STATES_PERIOD_S = 0.02
"""How often the team's states are read while every controller is sending [s]; every loop
while the guard may have to fly a vehicle itself."""
LOG_FLUSH_S = 0.1
CONNECT_TIMEOUT_S = 10.0
POSE_FRESH_S = 0.05
STALL_S = 0.1
"""A controller silent this long [s] in the air has stalled: the guard takes its vehicles
over. A controller that dies is noticed at once (its socket disconnects)."""
LAST_STOP_REPEATS = 3
ZERO = Setpoint(0.0, 0.0, 0.0, 0)


def command_endpoint(ctx: ProcessContext, radio: str) -> str:
    return private_endpoint(ctx.config.bus, ctx.args.ipc_dir, f"cmd-{radio}")


def main(ctx: ProcessContext) -> None:
    cfg, radio = ctx.config, ctx.args.target
    if radio not in cfg.radios:
        raise ValueError(f"--target must name a radio of the config, got {radio!r}")
    if ctx.args.standby:
        from drivers.radio import cflib_link, fake_dongle  # noqa: F401  (imported while waiting)
    lock, took_over = hold_the_lock(ctx, f"link-{radio}")
    if not ctx.running:
        return
    if took_over:
        ctx.event("standby_took_over", "", f"{ctx.name} took the radio {radio}")
    resume = ctx.args.resume or took_over
    vehicles = list(cfg.vehicles_on(radio))
    period = 1.0 / cfg.radios[radio].command_rate_hz
    calibration = {v: cfg.vehicles[v].thrust for v in vehicles}
    pull = ctx.bus.context.socket(zmq.PULL)
    pull.setsockopt(zmq.CONFLATE, 1)
    pull.linger = 0
    pull.bind(command_endpoint(ctx, radio))
    edge = registry.EdgeContext(ctx.bus, ctx.pub, ctx.clock, ctx.args.ipc_dir)
    link = registry.radio_link(cfg, radio, edge)
    if resume:
        # restarted mid-flight: the vehicles are configured and flying; stream at once and
        # let the full connection (parameters, logs) complete behind the setpoints
        link.connect(CONNECT_TIMEOUT_S, resume=True)
        ctx.event("link_resumed", "", "streaming before the full connection completes")
    else:
        link.connect(CONNECT_TIMEOUT_S)
        _check_calibrations(cfg, link, vehicles)
    team = TeamView(ctx.bus, cfg.vehicle_names)
    radio_cfg = cfg.radios[radio]
    settings = GuardSettings(
        takeover_s=STALL_S,
        failsafe=cfg.supervisor.failsafe,
        takeover=radio_cfg.takeover,
        handover_speed_m_s=radio_cfg.handover_speed_m_s,
    )
    monitor = pull.get_monitor_socket(zmq.EVENT_DISCONNECTED)
    floors = {v: cfg.vehicles[v].pad_m[2] for v in vehicles}
    weights = {v: cfg.vehicles[v].mass_kg * GRAVITY_M_S2 for v in vehicles}
    leave = {v: tuple(cfg.vehicles[v].pad_m[i] - cfg.start_position(v)[i] for i in (0, 1))
             for v in vehicles}  # fmt: skip
    guard = LinkGuard(vehicles, settings, floors, ctx.clock.now(), weights, leave_xy=leave)
    sender = Sender(ctx, link, calibration, period)
    ctx.log.flush_every_s = LOG_FLUSH_S
    ctx.ready()
    last_stats = last_states = -math.inf
    try:
        while ctx.running:
            batch = _receive(pull, period)
            now = ctx.clock.now()
            if _disconnected(monitor):
                guard.controller_lost()
                ctx.event("controller_lost", "", "the controller process disconnected")
            fresh = _unpack(batch, guard, now) if batch is not None else {}
            guarding = any(now - g.last_command_s > period or g.latched == "takeover"
                           for g in guard.vehicles.values())  # fmt: skip
            read_states = guarding or now - last_states >= STATES_PERIOD_S
            team.read(now, read_states)
            if read_states:
                _feed_poses(link.send_extpose, team, vehicles, now)
            last_states = now if read_states else last_states
            phase = team.phase_name(now)
            for v in vehicles:
                others = [o.x for name, o in team.observations.items() if name != v]
                sent = guard.decide(v, now, fresh.get(v), team.observations.get(v), others,
                                    phase, team.action_for(v, now))  # fmt: skip
                for why in guard.vehicles[v].events:
                    ctx.event("link_failsafe", v, why)
                    if guard.vehicles[v].latched == "cut" and not why.startswith(LANDED):
                        ctx.event("vehicle_cut", v, why)  # the supervisor lands those below
                guard.vehicles[v].events.clear()
                if sent is not None and sent.mode == "handover":
                    link.hand_over_landing(v, *sent.landing)
                elif sent is not None and sent.mode == "estop":
                    link.emergency_stop(v)
                elif sent is not None:
                    sender.send(v, sent, batch if v in fresh else None, now)
            if now - last_stats >= STATS_PERIOD_S:
                last_stats = now
                _stats(ctx, link, radio, vehicles, now, sender.thrust_n)
            ctx.heartbeat()
    finally:
        lock.loop_ended()
        sender.last_stop(vehicles)
        link.close()
        pull.disable_monitor()
        monitor.close()
        pull.close()
        lock.close()


def _check_calibrations(cfg, link, vehicles) -> None:
    """Refuse to arm (LinkError) a vehicle whose firmware is not the one its thrust record is
    for (the launcher's pre-flight check said so before; the vehicle may have been swapped)."""
    for v in vehicles:
        info = link.firmware(v)
        release, device = (info.release, info.device_type) if info else ("", "")
        why = cfg.vehicles[v].thrust.firmware_mismatch(release, device)
        if why:
            link.close()
            raise LinkError(f"{v}: {why} (vehicles.{v}.thrust): refusing to arm")


def _feed_poses(send_extpose, team: TeamView, vehicles, now: float) -> None:
    """Each vehicle's newest mocap pose to its onboard estimator (the link sends at most its
    ``extpose_rate_hz``, newest wins), so a landing handed to the firmware's high-level
    commander starts from a right estimate."""
    for v in vehicles:
        o = team.observations.get(v)
        if o is not None and now - o.t_s <= POSE_FRESH_S:
            send_extpose(v, o.x[0:3], o.x[6:10])


def _receive(pull, period: float) -> CommandBatch | None:
    """The newest command batch within one period, or None."""
    if not wait_readable(pull, period):
        return None
    try:
        return codec.decode(pull.recv(zmq.NOBLOCK), CommandBatch)
    except (zmq.Again, codec.DecodeError):
        return None


def _disconnected(monitor) -> bool:
    """Whether the controller's connection dropped since the last call."""
    lost = False
    while monitor.poll(0):
        event = zmq.utils.monitor.recv_monitor_message(monitor)
        lost = lost or event["event"] == zmq.EVENT_DISCONNECTED
    return lost


def _unpack(batch: CommandBatch, guard: LinkGuard, now: float) -> dict[str, Sent]:
    out = {}
    for i, v in enumerate(batch.vehicles):
        if v not in guard.vehicles:
            continue
        guard.command_arrived(v, now, batch.hover_thrust_n[i], batch.thrust_n[i], batch.modes[i])
        rates = tuple(batch.body_rates_rad_s[3 * i : 3 * i + 3])
        out[v] = Sent(batch.thrust_n[i], rates, batch.status[i], batch.modes[i])
    return out


class Sender:
    """Encodes and sends setpoints, logs them, and streams their timing."""

    def __init__(self, ctx, link, calibration, period_s: float) -> None:
        self.ctx, self.link, self.calibration, self.period_s = ctx, link, calibration, period_s
        self.last_sent_s = dict.fromkeys(calibration, -math.inf)
        self.last_timing_s = dict.fromkeys(calibration, -math.inf)
        self.late = dict.fromkeys(calibration, 0)
        self.airborne = dict.fromkeys(calibration, False)
        self.thrust_n = dict.fromkeys(calibration, math.nan)

    def send(self, vehicle: str, sent: Sent, batch: CommandBatch | None, now: float) -> None:
        """Send ``sent`` now if it is a new command, or if a period passed (failsafes)."""
        if batch is None and now - self.last_sent_s[vehicle] < self.period_s:
            return
        sp = encode_setpoint(sent.thrust_n, sent.rates, self.calibration[vehicle])
        self.link.send_setpoint(vehicle, sp)
        handed = self.ctx.clock.now()
        self.last_sent_s[vehicle] = handed
        self.airborne[vehicle] = sp.thrust > 0
        self.thrust_n[vehicle] = sent.thrust_n
        from_batch = batch is not None and sent.mode not in ("takeover", "blind", "cut")
        tick_t = batch.t_s if from_batch else math.nan
        state_t = math.nan
        if from_batch:
            i = batch.vehicles.index(vehicle)
            state_t = batch.state_t_s[i] or math.nan
            self.late[vehicle] += handed > batch.deadline_s
        self.ctx.log.append_command(handed, vehicle, sent.thrust_n, sent.rates, sent.status,
                                    state_t, tick_t)  # fmt: skip
        if handed - self.last_timing_s[vehicle] >= TIMING_PERIOD_S:
            self.last_timing_s[vehicle] = handed
            self.ctx.pub.publish(TimingStats(
                t_s=handed, seq=self.ctx.pub.seq(), process=self.ctx.name, vehicle=vehicle,
                period_ms=self.period_s * 1e3,
                solve_ms=max((handed - tick_t) * 1e3, 0.0) if from_batch else 0.0,
                late_ticks=self.late[vehicle],
                mocap_to_command_ms=max((handed - state_t) * 1e3, 0.0)
                if math.isfinite(state_t) else math.nan,
                status=sent.status,
            ))  # fmt: skip
            self.ctx.pub.publish(Command(
                t_s=handed, seq=self.ctx.pub.seq(), vehicle=vehicle,
                thrust_n=max(sent.thrust_n, 0.0), body_rates_rad_s=sent.rates,
                status=sent.status if from_batch and sent.status in COMMAND_STATUS
                else "failsafe",
                state_t_s=state_t if math.isfinite(state_t) else handed,
            ))  # fmt: skip

    def last_stop(self, vehicles) -> None:
        """Zero thrust to every vehicle, a few times, and the emergency stop to vehicles that
        were in the air."""
        for _ in range(LAST_STOP_REPEATS):
            for v in vehicles:
                with contextlib.suppress(Exception):  # the link may already be gone
                    self.link.send_setpoint(v, ZERO)
        for v in vehicles:
            if self.airborne[v]:
                with contextlib.suppress(Exception):
                    self.link.emergency_stop(v)


def _stats(ctx, link, radio: str, vehicles, now: float, thrust_n: dict) -> None:
    """Each vehicle's link health, battery and last commanded thrust (the supervisor's link
    and load-compensated battery rules read them)."""
    for v in vehicles:
        c = link.stats(v)
        ctx.pub.publish(LinkStats(
            t_s=now, seq=ctx.pub.seq(), radio=radio, vehicle=v, sent=c.sent,
            acked=c.acked, lost=c.lost, latency_ms=c.latency_ms,
            ack_ratio=c.ack_ratio, battery_v=c.battery_v, thrust_n=thrust_n[v],
            onboard_yaw_rad=c.onboard_yaw_rad,
        ))  # fmt: skip


if __name__ == "__main__":
    main_of("link", main)
