"""In-process closed-loop simulation: the team's controllers and the mock plant on one
simulated clock, with no bus (tests, campaigns, training data).

Event-driven: the plant integrates at its physics rate between events; motion-capture frames
are measured at the mocap rate and reach the ground station after their latency; each radio
runs its vehicles' controllers at its command rate on what mocap has delivered so far; each
command crosses its radio link (latency, jitter, loss) as a firmware setpoint. The wall time
a solve takes does not advance the simulated clock; a solve longer than the radio's period
shared by its vehicles is counted as a late tick.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drivers.radio.setpoint import Setpoint, encode_setpoint
from groundstation import compose, metrics
from groundstation.control.reference import ReferenceTable
from models.flightlog import FlightLogWriter
from models.plant.link import CommandChannel
from models.plant.sensors import MocapSensor, VelocityEstimator
from models.state import NX, POS

_STOP = Setpoint(0.0, 0.0, 0.0, 0)  # unlocks the thrust lock before flight, stops motors after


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
    controller: object
    ctrl_state: object
    channel: CommandChannel
    link: object
    reference: object
    table: object = None
    observed: np.ndarray | None = None
    observed_t: float = -math.inf
    velocity: object = None
    solve_ms: list = field(default_factory=list)
    statuses: list = field(default_factory=list)
    late: int = 0


def simulate(
    config,
    seed: int = 0,
    log_dir: Path | None = None,
    compile_code: bool = True,
    progress: Callable[[float, float], None] | None = None,
    extra_interactions=(),
) -> SimResult:
    """Fly the config's flight in the mock plant and return per-vehicle metrics.

    ``extra_interactions`` are InteractionModels added to the plant's own aerodynamics (e.g.
    an unknown force for a test)."""
    wall0 = time.perf_counter()
    refs = compose.references(config)
    plant = compose.build_plant(config, seed, extra_interactions)
    names = list(config.vehicle_names)
    sensor = MocapSensor(config.plant.mocap, names, seed=seed)
    estimator = VelocityEstimator(config.plant.mocap.velocity_cutoff_hz)
    team = {}
    for i, name in enumerate(names):
        ctrl = compose.build_controller(config, name, compile_code)
        channel = CommandChannel(config.plant.radio, seed=seed, stream=i)
        team[name] = _Vehicle(
            name,
            ctrl,
            ctrl.initial_state(),
            channel,
            channel.initial_state(),
            refs[name],
            ReferenceTable.of(refs[name]),
        )
    duration = max(r.duration_s for r in refs.values()) + 0.5
    writer = _open_log(config, log_dir, seed)
    pstate, mstate = plant.initial_state(), sensor.initial_state()
    truth_t, truth_x = [], []
    events: list = []
    queue = [(0.0, 0, name) for name in names]  # (time, kind 0 = control tick, vehicle)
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
            if arrived:
                setpoints[v.name] = arrived[-1].item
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
            _observe(team, frame, estimator, writer)
        while queue and queue[0][0] <= t:
            _, _, name = heapq.heappop(queue)
            _control(team[name], team, t, config, writer)
            heapq.heappush(queue, (t + compose.command_period_s(config, name), 0, name))
        if progress:
            progress(t, duration)

    if writer:
        for e in events:
            writer.append_event(e.t_s, "plant", e.kind, e.vehicle, e.detail)
        writer.close()
    return _result(
        config,
        team,
        np.array(truth_t),
        np.array(truth_x),
        events,
        duration,
        time.perf_counter() - wall0,
        log_dir,
    )


def _observe(team, frame, estimator, writer) -> None:
    """Turn a delivered mocap frame into the ground station's state estimate per vehicle."""
    for body in frame.bodies:
        v = team.get(body.name)
        if v is None:
            continue
        v.velocity = estimator.update(v.velocity, frame.t_s, body.position_m)
        v.observed = np.r_[body.position_m, v.velocity.velocity_m_s, body.quaternion_xyzw]
        v.observed_t = frame.t_s
        if writer:
            writer.append_state(
                frame.t_s,
                v.name,
                body.position_m,
                v.velocity.velocity_m_s,
                body.quaternion_xyzw,
                source="mocap",
            )


def _control(v: _Vehicle, team, t: float, config, writer) -> None:
    """One control tick of one vehicle: controller, then the radio link."""
    ref = v.reference
    if t >= ref.duration_s or v.observed is None:
        v.link = v.channel.send(v.link, t, _STOP)
        return
    ctrl = v.controller
    horizon = t + ctrl.settings.step_s * np.arange(ctrl.settings.horizon_steps + 1)
    neighbours = [o.observed for o in team.values() if o is not v and o.observed is not None]
    ahead = v.table.sample(horizon)
    v.ctrl_state, out = ctrl.step(
        v.ctrl_state,
        v.observed,
        neighbours,
        t,
        ahead,
        deadline_ms=np.inf,
        measured_t_s=v.observed_t,
    )
    radio = config.radio_of(v.name)
    period_ms = 1e3 / config.radios[radio].command_rate_hz
    budget_ms = period_ms / len(config.vehicles_on(radio))
    v.solve_ms.append(out.solve_ms)
    v.statuses.append(out.status)
    v.late += out.solve_ms > budget_ms
    cal = config.vehicles[v.name].thrust
    sp = encode_setpoint(float(out.u[0]), tuple(out.u[1:]), cal)
    v.link = v.channel.send(v.link, t, sp)
    if writer:
        writer.append_command(t, v.name, float(out.u[0]), out.u[1:], out.status, v.observed_t)
        writer.append_reference(t, v.name, ahead[0, :3], ahead[0, 3:])
        writer.append_timing(
            t, v.name, out.solve_ms, period_ms, v.late, 1e3 * (t - v.observed_t), out.status
        )


def _open_log(config, log_dir: Path | None, seed: int) -> FlightLogWriter | None:
    if log_dir is None:
        return None
    meta = compose.flight_meta_of(config, f"sim-{config.formation.name}-seed{seed}", seed=seed)
    return FlightLogWriter(Path(log_dir), "sim", meta)


def _result(config, team, truth_t, truth_x, events, duration, wall_s, log_dir) -> SimResult:
    names = list(config.vehicle_names)
    vehicles, traces = {}, {}
    collided = {n for e in events if e.kind == "collision" for n in _named(e, names)}
    for i, name in enumerate(names):
        v = team[name]
        phases = v.reference.phase_times
        window = (phases["settle"][0], phases["land"][0])
        ref = v.reference.sample(truth_t)
        pos = truth_x[:, i, POS]
        radio = config.radio_of(name)
        period_ms = 1e3 / config.radios[radio].command_rate_hz
        timing = metrics.timing(
            np.array(v.solve_ms), period_ms / len(config.vehicles_on(radio)), v.statuses
        )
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
