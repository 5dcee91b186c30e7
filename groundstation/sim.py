"""In-process closed-loop simulation: the team's controllers and the mock plant on one
simulated clock, with no bus (tests, campaigns, training data).

Event-driven: the plant integrates at its physics rate between events; motion-capture frames
are measured at the mocap rate and reach the ground station after their latency; each radio
runs the same per-tick loop as the runtime's controller process
(groundstation.loop.radio_loop: the vehicle loops with their modes and failsafes) at its
command rate on what mocap has delivered so far, and the same link guard as the link process
(groundstation.loop.link_guard); each command crosses its radio link (latency, jitter, loss)
as a firmware setpoint. The wall time a tick's solves take does not advance the simulated
clock; a tick whose solves together take longer than the radio's period is counted late
(groundstation.loop.ticker: the command would have reached the link after its deadline).

With ``supervise`` (implied by ``faults``) the supervisor's rules and the launcher's sequence
run too (groundstation.sim_safety: connect, arm, the reference, an abort on a land or stop
verdict, disarm), each vehicle acts on its own verdict action, the link guard on it too, and
the verdicts, phases and failsafes go into the flight log's events; ``faults``
(groundstation.sim_faults) are injected at the mocap frames, the radio links, the
controllers and the plant. Without it the supervisor is always ok and the reference starts
at t = 0.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from drivers.radio.setpoint import Setpoint, encode_setpoint
from drivers.radio.vehicle_sender import WATCHDOG_PERIOD_S
from groundstation import compose, metrics
from groundstation.control.reference import ReferenceTable
from groundstation.flight_meta import flight_meta_of
from groundstation.loop import estimator
from groundstation.loop.link_guard import GRAVITY_M_S2, LANDED, GuardSettings, LinkGuard, Sent
from groundstation.loop.radio_loop import PhaseView, RadioLoop
from groundstation.loop.ticker import Ticker
from groundstation.loop.vehicle_loop import OWN_STALE_FACTOR, Observation, VehicleLoop
from groundstation.sim_faults import (
    FaultyController,
    TumbleTorque,
    command_lost,
    seen_frame,
    stalled,
)
from groundstation.sim_safety import SimSupervisor
from models.flightlog import FlightLogWriter
from models.plant.firmware_wire import PORT_SUPERVISOR, CrtpPacket
from models.plant.link import CommandChannel
from models.plant.sensors import MocapSensor
from models.state import NX, POS

_STOP = Setpoint(0.0, 0.0, 0.0, 0)  # unlocks the thrust lock before flight, stops motors after
DONE_TAIL_S = 0.3  # simulated after the sequence is done [s]
_WATCHDOG = CrtpPacket(PORT_SUPERVISOR, 1, bytes([4]))
"""An emergency-stop watchdog notification (cflib Supervisor.send_emergency_stop_watchdog)."""


@dataclass(frozen=True)
class VehicleResult:
    """One vehicle's metrics over one simulated flight."""

    variant: str
    rate_hz: float
    tracking: metrics.TrackingMetrics
    timing: metrics.TimingMetrics
    min_separation_m: dict[str, float]
    collided: bool


@dataclass(frozen=True)
class SimResult:
    vehicles: dict[str, VehicleResult]
    events: list = field(default_factory=list)
    sim_s: float = 0.0
    wall_s: float = 0.0
    log_dir: Path | None = None
    traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    phase_times: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    solve_ms: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class _Vehicle:
    """Mutable per-vehicle bookkeeping of the shell loop (the core objects stay pure)."""

    name: str
    loop: VehicleLoop
    channel: CommandChannel
    link: object
    reference: object
    observed: Observation | None = None
    track: estimator.Track | None = None
    solve_ms: list = field(default_factory=list)
    statuses: list = field(default_factory=list)
    watchdog_next_s: float = math.inf  # the next emergency-stop watchdog notification


@dataclass
class _Radio:
    """One radio's shared loop, ticker and link guard."""

    name: str
    period_s: float
    loop: RadioLoop
    ticker: Ticker
    guard: LinkGuard


def simulate(
    config,
    seed: int = 0,
    log_dir: Path | None = None,
    compile_code: bool = True,
    progress: Callable[[float, float], None] | None = None,
    extra_interactions=(),
    faults=(),
    supervise: bool = False,
) -> SimResult:
    """Fly the config's flight in the mock plant and return per-vehicle metrics.

    ``extra_interactions`` are InteractionModels added to the plant's own aerodynamics (e.g.
    an unknown force for a test); ``faults`` (groundstation.sim_faults.Fault) are injected,
    under the supervisor (``supervise``)."""
    wall0 = time.perf_counter()
    refs = compose.references(config)
    names = list(config.vehicle_names)
    faults = tuple(faults)
    if any(f.kind == "tumble" for f in faults):
        extra_interactions = (*extra_interactions, TumbleTorque(faults, names))
    plant = compose.build_plant(config, seed, extra_interactions)
    sup = SimSupervisor(config, refs[names[0]]) if supervise or faults else None
    own_stale_s = OWN_STALE_FACTOR * config.supervisor.mocap_stale_s if sup else math.inf
    rng = np.random.default_rng([seed, 11])
    sensor = MocapSensor(config.plant.mocap, names, seed=seed)
    gate = estimator.EstimatorSettings(
        config.plant.mocap.velocity_cutoff_hz,
        **{f.name: getattr(config.mocap.gate, f.name) for f in fields(config.mocap.gate)},
    )
    team = {}
    for i, name in enumerate(names):
        ctrl = compose.build_controller(config, name, compile_code)
        if any(f.vehicle == name for f in faults):
            period_ms = 1e3 / config.radios[config.radio_of(name)].command_rate_hz
            ctrl = FaultyController(ctrl, faults, name, period_ms)
        ref = refs[name]
        loop = VehicleLoop(
            ctrl, ReferenceTable.of(ref), config.vehicles[name].pad_m[2],
            config.supervisor.failsafe, own_stale_s=own_stale_s,
            leave_xy=np.asarray(ref.pad[:2]) - np.asarray(ref.start[:2]),
        )  # fmt: skip
        channel = CommandChannel(config.plant.radio, seed=seed, stream=i)
        team[name] = _Vehicle(name, loop, channel, channel.initial_state(), ref)
    radios = {}
    for r in config.radios:
        period = 1.0 / config.radios[r].command_rate_hz
        on = config.vehicles_on(r)
        floors = {v: config.vehicles[v].pad_m[2] for v in on}
        weights = {v: config.vehicles[v].mass_kg * GRAVITY_M_S2 for v in on}
        settings = GuardSettings(failsafe=config.supervisor.failsafe)
        radios[r] = _Radio(r, period, RadioLoop({v: team[v].loop for v in on}),
                           Ticker(period, 0.0), LinkGuard(on, settings, floors, 0.0,
                                                          weights_n=weights,
                                                          assume_thrusting=False,
                                                          leave_xy={v: team[v].loop.leave_xy
                                                                    for v in on}))  # fmt: skip
    duration = max(r.duration_s for r in refs.values()) + 0.5
    if sup:
        duration = sup.plan.connect_timeout_s + sup.deadline_s
    writer = _open_log(config, log_dir, seed)
    pstate, mstate = plant.initial_state(), sensor.initial_state()
    truth_t, truth_x = [], []
    events: list = []
    queue = [(0.0, r) for r in radios]  # (time of the radio's next control tick, radio)
    heapq.heapify(queue)
    for name in names:
        team[name].link = team[name].channel.send(team[name].link, 0.0, _STOP)

    t = 0.0
    while t < duration:
        t_tick = queue[0][0]
        t_mocap = sensor.next_capture_s(mstate)
        t_link = min(v.channel.next_arrival_s(v.link) for v in team.values())
        t = min(t_tick, t_mocap, t_link, duration)
        pstate, ev = plant.step(pstate, {}, t)
        events += ev
        setpoints = {}
        for v in team.values():
            v.link, arrived = v.channel.deliver(v.link, t)
            if arrived:  # supervised: every packet (setpoints and watchdog notifications)
                setpoints[v.name] = [a.item for a in arrived] if sup else arrived[-1].item
        if setpoints:
            pstate, ev = plant.step(pstate, setpoints, t)
            events += ev
        if t_mocap <= t:
            true_states = plant.true_states(pstate)
            mstate = sensor.capture(mstate, t, true_states)
            truth_t.append(t)
            truth_x.append(true_states)
            if writer:
                for i, name in enumerate(names):
                    writer.append_state_vector(t, name, true_states[i], source="plant")
        mstate, frames = sensor.due(mstate, t)
        for frame in frames:
            _observe(team, seen_frame(faults, frame), gate, writer, sup, t)
        while queue and queue[0][0] <= t:
            _, r = heapq.heappop(queue)
            if sup:
                sup.tick(t, {n: v.observed for n, v in team.items() if v.observed})
            _control(radios[r], team, t, config, writer, sup, faults, rng)
            heapq.heappush(queue, (radios[r].ticker.next_s, r))
        if sup and sup.seq.finished:
            duration = min(duration, sup.seq.entered_t_s + DONE_TAIL_S)
        if progress:
            progress(t, duration)

    if writer:
        for e in events:
            writer.append_event(e.t_s, "plant", e.kind, e.vehicle, e.detail)
        for row in sup.events if sup else ():
            writer.append_event(*row)
        writer.close()
    return _result(
        config,
        team,
        radios,
        np.array(truth_t),
        np.array(truth_x),
        events,
        duration,
        time.perf_counter() - wall0,
        log_dir,
        sup.seq.reference_start_t_s if sup else 0.0,
    )


def _observe(team, frame, gate, writer, sup, now_s) -> None:
    """Turn a delivered mocap frame into the ground station's state estimate per vehicle
    (groundstation.loop.estimator, the mocap process's estimator and outlier gate)."""
    if sup:
        rejected = {n: v.track.rejected for n, v in team.items() if v.track}
        sup.frame(now_s, {b.name for b in frame.bodies}, rejected)
    for body in frame.bodies:
        v = team.get(body.name)
        if v is None:
            continue
        others = [o.track.position_m for o in team.values() if o is not v and o.track]
        step = estimator.update(gate, v.track, frame.t_s, body.position_m,
                                body.quaternion_xyzw, others, now_s)  # fmt: skip
        v.track = step.track
        if not step.accepted:
            if sup and step.track is not None:  # published unseen, with why
                t = step.track
                x = np.r_[t.position_m, t.velocity_m_s, t.quaternion_xyzw]
                sup.state(v.name, frame.t_s, x, now_s, refused=step.reason)
            continue
        t = step.track
        v.observed = Observation(frame.t_s, np.r_[t.position_m, t.velocity_m_s, t.quaternion_xyzw])
        if writer:
            writer.append_state(frame.t_s, v.name, t.position_m, t.velocity_m_s,
                                t.quaternion_xyzw, source="mocap")  # fmt: skip
        if sup:
            sup.state(v.name, frame.t_s, v.observed.x, now_s)


def _control(radio: _Radio, team, t: float, config, writer, sup=None, faults=(), rng=None):
    """One control tick of one radio: the shared loop, the link guard, then the radio link.

    Unsupervised, the team reference runs from t = 0, the flight ends (zero thrust) when it
    does, and the supervisor is always ok; supervised, ``sup`` gives the phase and each
    vehicle's action."""
    ticker = radio.ticker
    ticker.start(t)
    observations = {n: v.observed for n, v in team.items() if v.observed is not None}
    if sup:
        phase = sup.phase()

        def action_for(vehicle):
            return sup.action_for(vehicle, t)
    else:
        in_flight = t < max(team[n].reference.duration_s for n in radio.loop.loops)
        phase = PhaseView("trajectory" if in_flight else "done", 0.0, True)

        def action_for(vehicle):
            return "ok"

    commands = radio.loop.tick(t, observations, phase, action_for)
    stops = {c.vehicle for c in commands if faults and stalled(faults, c.vehicle, t)}
    compute_s = 0.0
    for c in commands:
        v, tick = team[c.vehicle], c.tick
        stopped = c.vehicle in stops
        out = None if stopped else tick.output
        if out is not None:
            compute_s += out.solve_ms * 1e-3
            v.solve_ms.append(out.solve_ms)
            v.statuses.append(out.status)
        send = tick.send and not stopped
        if send:
            radio.guard.command_arrived(c.vehicle, t, tick.hover_thrust_n, tick.thrust_n,
                                        tick.mode)  # fmt: skip
        proposal = Sent(tick.thrust_n, tick.rates, tick.status, tick.mode) if send else None
        own = (v.observed.t_s, v.observed.x) if v.observed is not None else None
        others = [o.x for n, o in observations.items() if n != c.vehicle]
        sent = radio.guard.decide(c.vehicle, t, proposal, own, others, phase.name,
                                  action_for(c.vehicle))  # fmt: skip
        if sup:
            _guard_events(radio, c.vehicle, t, sup)
        if sup and not stopped:
            late = radio.ticker.late
            sup.controller(c.vehicle, t, tick.status if out is None else out.status,
                           out.solve_ms if out else 0.0, late, radio.period_s * 1e3)  # fmt: skip
        if sent is None:
            continue
        cal = config.vehicles[c.vehicle].thrust
        sp = encode_setpoint(float(sent.thrust_n), tuple(sent.rates), cal)
        lost = bool(faults) and command_lost(faults, c.vehicle, t, rng)
        if sup:
            sup.sent(c.vehicle, t, lost)
        if not lost:
            v.link = v.channel.send(v.link, t, sp)
        if sup:
            _feed_watchdog(v, t, sent.thrust_n, faults, rng)
        if writer:
            writer.append_command(t, c.vehicle, sent.thrust_n, sent.rates, sent.status,
                                  c.state_t_s, t)  # fmt: skip
            if tick.reference_now is not None:
                writer.append_reference(t, c.vehicle, tick.reference_now[:3],
                                        tick.reference_now[3:])  # fmt: skip
    ticker.finish(t + compute_s)
    if writer:
        for c in commands:
            out = c.tick.output
            if out is not None and c.vehicle not in stops:
                age_ms = 1e3 * (t - c.state_t_s)
                writer.append_timing(t, c.vehicle, out.solve_ms, radio.period_s * 1e3,
                                     ticker.late, age_ms, out.status)  # fmt: skip


def _feed_watchdog(v: _Vehicle, t: float, thrust_n: float, faults, rng) -> None:
    """The link's emergency-stop watchdog notifications (drivers.radio.vehicle_sender: from
    the first setpoint with thrust, every WATCHDOG_PERIOD_S, lost like the setpoints)."""
    if thrust_n > 0.0 and math.isinf(v.watchdog_next_s):
        v.watchdog_next_s = t
    if t >= v.watchdog_next_s:
        v.watchdog_next_s += WATCHDOG_PERIOD_S
        if not command_lost(faults, v.name, t, rng):
            v.link = v.channel.send(v.link, t, _WATCHDOG)


def _guard_events(radio: _Radio, vehicle: str, t: float, sup: SimSupervisor) -> None:
    """The link guard's failsafe events, as the link process logs and publishes them."""
    g = radio.guard.vehicles[vehicle]
    for why in g.events:
        sup.events.append((t, f"link-{radio.name}", "link_failsafe", vehicle, why))
        if g.latched == "cut" and not why.startswith(LANDED):
            sup.link_cut(vehicle, t, f"link-{radio.name}", why)
    g.events.clear()


def _open_log(config, log_dir: Path | None, seed: int) -> FlightLogWriter | None:
    if log_dir is None:
        return None
    meta = flight_meta_of(config, f"sim-{config.formation.name}-seed{seed}", seed=seed)
    return FlightLogWriter(Path(log_dir), "sim", meta)


def _result(config, team, radios, truth_t, truth_x, events, duration, wall_s, log_dir, ref0=0.0):
    """Metrics of the flight; ``ref0``: when the team reference started [s]."""
    names = list(config.vehicle_names)
    vehicles, traces = {}, {}
    collided = {n for e in events if e.kind == "collision" for n in _named(e, names)}
    for i, name in enumerate(names):
        v = team[name]
        phases = v.reference.phase_times
        window = (ref0 + phases["settle"][0], ref0 + phases["land"][0])
        ref = v.reference.sample(truth_t - ref0)
        pos = truth_x[:, i, POS]
        radio = config.radio_of(name)
        timing = metrics.timing(np.array(v.solve_ms), radios[radio].ticker.late, v.statuses)
        seps = {
            other: metrics.min_separation(pos, truth_x[:, j, POS])
            for j, other in enumerate(names)
            if other != name
        }
        vehicles[name] = VehicleResult(
            config.controller_for(name).variant,
            config.radios[radio].command_rate_hz,
            metrics.tracking(truth_t, pos, ref[:, :3], window),
            timing,
            seps,
            name in collided,
        )
        traces[name] = {
            "t_s": truth_t,
            "position_m": pos,
            "reference_m": ref[:, :3],
            "state": truth_x[:, i, :NX],
        }
    phases = {n: team[n].reference.phase_times for n in names}
    solves = {n: np.asarray(team[n].solve_ms) for n in names}
    return SimResult(vehicles, events, duration, wall_s, log_dir, traces, phases, solves)


def _named(event, names: list[str]) -> list[str]:
    return [n for n in names if n == event.vehicle or n in event.detail.split()]
