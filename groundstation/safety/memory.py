"""What the supervisor remembers between verdicts, and how each message updates it (pure).

Every ``remember_*`` takes the memory, one message and the supervisor's clock ``now_s`` (s,
flight clock) and returns a new memory; nothing is mutated. Timers that need a history (how
long a vehicle has been tilted, outside the fence, below a battery limit) are kept here and
advanced by the stamps of the messages that carry the evidence.

A state stamped more than ``future_tolerance_s`` ahead of ``now_s`` is **rejected and
counted**, never kept: kept, it would look fresh for as long as its stamp stays ahead, so
staleness would never fire and the geofence would judge a frozen position.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from groundstation.config import SupervisorSettings
from groundstation.messages import (
    ControlDiagnostics,
    Heartbeat,
    LinkStats,
    MocapHealth,
    TimingStats,
    VehicleState,
)
from models.plant.battery import BatteryParams, open_circuit_estimate_v

NAN = math.nan
UPSIDE_DOWN_DEG = 101.5
"""Tilt beyond which the firmware calls a vehicle upside down: its supervisor's
SUPERVISOR_TUMBLE_CHECK_ACCEPTED_UPSIDEDOWN_ACCZ = -0.2 g (crazyflie-firmware
src/platform/interface/platform_defaults.h), acos(-0.2) = 101.5 deg."""
UPSIDE_DOWN_S = 0.1
"""... for SUPERVISOR_TUMBLE_CHECK_ACCEPTED_UPSIDEDOWN_TIME = 100 ms (same file)."""


def tilt_deg(q_xyzw) -> float:
    """Angle between body z and world z [deg] for a quaternion [qx, qy, qz, qw]."""
    qx, qy, _, _ = q_xyzw
    cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))


def outside_axes(p, lo, hi) -> list[int]:
    """Axes on which point ``p`` lies outside the box [lo, hi]."""
    return [i for i, (a, x, b) in enumerate(zip(lo, p, hi, strict=True)) if not a <= x <= b]


@dataclass(frozen=True)
class Timers:
    """Per-vehicle run starts [s, state stamps]; NaN: the condition does not hold now."""

    tilted_since_s: float = NAN
    upside_down_since_s: float = NAN
    outside_since_s: float = NAN
    flipping_since_s: float = NAN
    """Since when the mocap process has refused the vehicle's poses, the run started by a
    refused flip (the attitude turned faster than the gyro's range; any refused pose
    continues the run, an accepted one ends it)."""
    refused_s: float = NAN
    """Stamp of the newest refused pose of that run."""


@dataclass(frozen=True)
class Rejected:
    """States refused for a future stamp: how many, when the last came, how far ahead [s]."""

    count: int = 0
    last_s: float = NAN
    ahead_s: float = 0.0


@dataclass(frozen=True)
class Battery:
    """Load-compensated open-circuit voltage [V] and since when it is below each limit."""

    ocv_v: float = NAN
    measured_v: float = NAN
    below_warn_since_s: float = NAN
    below_critical_since_s: float = NAN


@dataclass(frozen=True)
class LinkWatch:
    """When a vehicle's link last answered: ``acked`` (the cumulative count last seen),
    ``acked_s`` (supervisor clock [s] of the LinkStats whose count grew; NaN: no ack yet),
    ``sent_at_ack`` (the cumulative sent count then), ``low_since_s`` (since when the recent
    ack ratio is at or below ``link_dead_ack_ratio``; NaN: it is not, or unknown)."""

    acked: int = 0
    acked_s: float = NAN
    sent_at_ack: int = 0
    low_since_s: float = NAN


@dataclass(frozen=True)
class Controller:
    """Recent controller samples: (heard s, status) and (stamp s, cumulative late ticks)."""

    statuses: tuple[tuple[float, str], ...] = ()
    late: tuple[tuple[float, int], ...] = ()


@dataclass(frozen=True)
class Memory:
    """Everything the rules know. ``heard_s``: when each process's heartbeat arrived;
    ``cut``: vehicles the supervisor has cut (latched) -> why."""

    states: Mapping[str, VehicleState] = field(default_factory=dict)
    heard_s: Mapping[str, float] = field(default_factory=dict)
    process_state: Mapping[str, str] = field(default_factory=dict)
    timers: Mapping[str, Timers] = field(default_factory=dict)
    rejected: Mapping[str, Rejected] = field(default_factory=dict)
    links: Mapping[str, LinkStats] = field(default_factory=dict)
    link_heard_s: Mapping[str, float] = field(default_factory=dict)
    link_watch: Mapping[str, LinkWatch] = field(default_factory=dict)
    battery: Mapping[str, Battery] = field(default_factory=dict)
    health: MocapHealth | None = None
    health_heard_s: float = NAN
    outliers_seen: Mapping[str, int] = field(default_factory=dict)
    outliers_new_s: Mapping[str, float] = field(default_factory=dict)
    controllers: Mapping[str, Controller] = field(default_factory=dict)
    to_radio_ms: Mapping[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    """Per vehicle, recent (stamp s, ms from the controller's tick to the radio driver)."""
    cut: Mapping[str, str] = field(default_factory=dict)
    hover: Mapping[str, Any] = field(default_factory=dict)  # hover_watch.HoverWatch
    a_model_z: Mapping[str, float] = field(default_factory=dict)  # modelled, m/s^2


def remember_state(
    memory: Memory, msg: VehicleState, now_s: float, settings: SupervisorSettings
) -> Memory:
    """Keep ``msg`` if valid, newer than what is known and not from the future."""
    v = msg.vehicle
    ahead = msg.t_s - now_s
    if ahead > settings.future_tolerance_s:
        old = memory.rejected.get(v, Rejected())
        new = Rejected(old.count + 1, now_s, ahead)
        return replace(memory, rejected={**memory.rejected, v: new})
    known = memory.states.get(v)
    if not msg.valid:
        return _refused(memory, msg) if msg.refused else memory
    if known is not None and known.t_s >= msg.t_s:
        return memory
    timers = _advance(memory.timers.get(v, Timers()), msg, settings)
    return replace(memory, states={**memory.states, v: msg}, timers={**memory.timers, v: timers})


def _refused(memory: Memory, msg: VehicleState) -> Memory:
    """A pose the outlier gate refused: a flip starts (any refusal continues) a flipping run."""
    t = memory.timers.get(msg.vehicle, Timers())
    if not (msg.t_s > t.refused_s or math.isnan(t.refused_s)):
        return memory
    since = t.flipping_since_s
    if math.isnan(since) and msg.refused == "flip":
        since = msg.t_s
    if math.isnan(since):
        return memory
    t = replace(t, flipping_since_s=since, refused_s=msg.t_s)
    return replace(memory, timers={**memory.timers, msg.vehicle: t})


def _advance(t: Timers, msg: VehicleState, settings: SupervisorSettings) -> Timers:
    tilt = tilt_deg(msg.quaternion_xyzw)
    fence = settings.geofence
    outside = bool(outside_axes(msg.position_m, fence.min_m, fence.max_m))
    return Timers(
        _since(t.tilted_since_s, tilt > settings.tilt_max_deg, msg.t_s),
        _since(t.upside_down_since_s, tilt > UPSIDE_DOWN_DEG, msg.t_s),
        _since(t.outside_since_s, outside, msg.t_s),
    )  # an accepted pose ends a flipping run


def _since(since: float, holds: bool, t_s: float) -> float:
    if not holds:
        return NAN
    return t_s if math.isnan(since) else since


def remember_heartbeat(memory: Memory, msg: Heartbeat, heard_at_s: float) -> Memory:
    return replace(
        memory,
        heard_s={**memory.heard_s, msg.process: heard_at_s},
        process_state={**memory.process_state, msg.process: msg.state},
    )


def remember_link(
    memory: Memory, msg: LinkStats, now_s: float, settings: SupervisorSettings
) -> Memory:
    """Link counters (and when the link last answered: :func:`watch_link`) and the battery:
    the load-compensated voltage and its limit timers."""
    v = msg.vehicle
    watch = watch_link(memory.link_watch.get(v), msg, now_s, settings.link_dead_ack_ratio)
    out = replace(
        memory,
        links={**memory.links, v: msg},
        link_heard_s={**memory.link_heard_s, v: now_s},
        link_watch={**memory.link_watch, v: watch},
    )
    if math.isnan(msg.battery_v):
        return out
    limits = settings.battery
    params = BatteryParams(internal_resistance_ohm=limits.internal_resistance_ohm)
    ocv = open_circuit_estimate_v(msg.battery_v, msg.thrust_n, params)
    old = memory.battery.get(v, Battery())
    new = Battery(
        ocv,
        msg.battery_v,
        _since(old.below_warn_since_s, ocv < limits.warn_v, now_s),
        _since(old.below_critical_since_s, ocv < limits.critical_v, now_s),
    )
    return replace(out, battery={**memory.battery, v: new})


def watch_link(old: LinkWatch | None, msg: LinkStats, now_s: float, dead_ratio: float) -> LinkWatch:
    """``old`` after ``msg``: an ack count that grew is an answer at ``now_s``; one that shrank
    is a restarted link process (the standby that took the radio): its counters start again,
    and the silence is counted from its first report, not from the dead process's last
    answer (a restart takes longer than ``link_dead_s``). A NaN ack ratio (nothing in the
    window, or a link that knows no acks) is no evidence of a low ratio."""
    old = old or LinkWatch()
    low = math.isfinite(msg.ack_ratio) and msg.ack_ratio <= dead_ratio
    low_since = _since(old.low_since_s, low, now_s)
    if msg.acked < old.acked:  # restarted counters
        return LinkWatch(msg.acked, now_s, msg.sent if msg.acked > 0 else 0, low_since)
    if msg.acked > old.acked:
        return LinkWatch(msg.acked, now_s, msg.sent, low_since)
    return replace(old, low_since_s=low_since)


def remember_health(memory: Memory, msg: MocapHealth, now_s: float) -> Memory:
    """The mocap process's health; notes when each vehicle's rejected count last grew."""
    seen, new_s = dict(memory.outliers_seen), dict(memory.outliers_new_s)
    for v, n in zip(msg.vehicles, msg.rejected, strict=True):
        if n > seen.get(v, 0):
            new_s[v] = now_s
        seen[v] = n
    return replace(
        memory, health=msg, health_heard_s=now_s, outliers_seen=seen, outliers_new_s=new_s
    )


def remember_controller(
    memory: Memory, msg: TimingStats | ControlDiagnostics, now_s: float, window_s: float
) -> Memory:
    """A controller's status (and late-tick count, from TimingStats), kept for ``window_s``."""
    old = memory.controllers.get(msg.vehicle, Controller())
    keep = now_s - window_s
    statuses = tuple(s for s in old.statuses if s[0] >= keep) + ((now_s, msg.status),)
    late = tuple(s for s in old.late if s[0] >= msg.t_s - window_s)
    if isinstance(msg, TimingStats):
        late += ((msg.t_s, msg.late_ticks),)
    new = Controller(statuses, late)
    return replace(memory, controllers={**memory.controllers, msg.vehicle: new})


def remember_to_radio(memory: Memory, msg: TimingStats, window_s: float) -> Memory:
    """A link process's timing of one vehicle: how long the command of the controller's tick
    took to reach the radio driver (``solve_ms`` of the link's TimingStats,
    groundstation/processes/link.py), kept for ``window_s``. A command the link's own guard
    flew (``mocap_to_command_ms`` NaN: no controller tick behind it) is no sample."""
    if not math.isfinite(msg.mocap_to_command_ms):
        return memory
    old = memory.to_radio_ms.get(msg.vehicle, ())
    new = tuple(s for s in old if s[0] >= msg.t_s - window_s) + ((msg.t_s, msg.solve_ms),)
    return replace(memory, to_radio_ms={**memory.to_radio_ms, msg.vehicle: new})


def remember_cuts(memory: Memory, cut: Mapping[str, str]) -> Memory:
    """Latch the vehicles the last verdict cut (vehicle -> reason); a cut is never undone."""
    fresh = {v: r for v, r in cut.items() if v not in memory.cut}
    return replace(memory, cut={**memory.cut, **fresh}) if fresh else memory
