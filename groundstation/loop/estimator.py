"""The ground's state estimate of one vehicle from motion-capture poses, with the outlier gate.

Pure: explicit state in, state out, time as an argument (no clocks, no sockets). The mocap
process and the in-process simulator both call :func:`update` once per frame in which the
vehicle's rigid body is present.

Velocity is not measured: it is the backward difference of positions through a first-order
low-pass filter, ``v_k = v_{k-1} + a (dp / dt - v_{k-1})`` with ``a = dt / (dt + tau)`` and
``tau = 1 / (2 pi cutoff_hz)``; ``dt`` is the time between the poses actually accepted, so
occlusions lengthen it. The first pose, and the first after a gap longer than ``max_gap_s``
(no pose of the body at all, accepted or refused), give zero velocity.

The **outlier gate** rejects a pose no Crazyflie can fly, measured against the last accepted
pose ``dt`` seconds earlier:

- ``jump``: the position is further than ``a_max dt^2 / 2 + slack_m`` from where the last
  estimate (position + velocity x dt) puts it, or implies a speed above ``max_speed_m_s``;
- ``swap``: a pose off the estimate that lands within ``swap_radius_m`` of another vehicle's
  last position, or nearer to it than to the estimate (two rigid bodies exchanged by the
  mocap system; the caller passes the others' positions), whatever the time since the last
  pose;
- ``flip``: the attitude turned by more than ``max_rate_rad_s dt + slack_rad`` (a symmetric
  marker set solved the wrong way round, or a tumble faster than the gyro's range);
- ``bad``: not a pose (a non-finite number, a zero quaternion, a stamp not after the last
  pose's or ahead of the caller's clock).

The envelopes grow with ``dt``, so on their own they would let a persistent offset through
once it is flyable (0.5 m after 0.16 s; any attitude after 0.09 s). A refused pose therefore
starts a **candidate**: the track of the refused poses, filtered like the estimate, its turn
rate measured, and continued by every refused pose that is a flyable move of it (its own
one-frame position gate; any turn rate, so a tumble is one candidate). While a candidate
runs, a pose is accepted only if it passes the gate against the estimate *and* is nearer the
estimate's prediction than the candidate's (position miss over ``slack_m`` plus turn over
``slack_rad``): the body back where the vehicle is, after a glitch. A candidate never
replaces the estimate while poses keep coming: the ground cannot tell an offset body from a
wrong estimate, and flying a vehicle 0.5 m off in a stack is worse than not seeing it. So a
vehicle whose poses stay refused is unseen (valid False) and the staleness rule and the link
guard's blind paths take it, as an occluded one; only a pose after a gap of ``max_gap_s``
with no pose at all starts a fresh track (counted in ``reacquired``), and never one nearer
another vehicle's last position than its own (a swapped body: a track restarted on it flew
the top vehicle of the two-stack 0.5-0.7 m up in the fault matrix).

Quaternions are ``[qx, qy, qz, qw]`` (body to world, normalised on input); positions world
frame [m].
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

from models.rotation import quat_multiply_components

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
REASONS = ("jump", "swap", "flip", "bad")
"""Why a pose was refused (Update.reason)."""


@dataclass(frozen=True)
class EstimatorSettings:
    """Filter and gate constants.

    ``max_speed_m_s``: no Crazyflie 2.1 flies 10 m/s (a vehicle cut at the geofence ceiling of
    2 m hits the floor at 6.3 m/s). ``max_accel_m_s2``: 4 x 0.18 N (thrust upgrade kit,
    crazyflie-firmware platform_defaults_cf2.h THRUST_MAX) on 34 g is 21 m/s^2, plus gravity
    when cut: 31 m/s^2, rounded up to 40. ``max_rate_rad_s``: the BMI088 gyro's 2000 deg/s
    range (35 rad/s). ``slack_m`` / ``slack_rad``: mocap noise and the filter lag of the
    velocity over one frame. ``swap_radius_m``: closer than half a body length to another
    vehicle's last position. ``future_s``: a pose stamped further ahead of the caller's clock
    is refused (accepted, it would lock out every true pose after it).
    """

    cutoff_hz: float = 20.0
    max_gap_s: float = 0.5
    max_speed_m_s: float = 10.0
    max_accel_m_s2: float = 40.0
    max_rate_rad_s: float = 35.0
    slack_m: float = 0.03
    slack_rad: float = 0.1
    swap_radius_m: float = 0.05
    future_s: float = 0.05

    def __post_init__(self) -> None:
        if not self.cutoff_hz > 0.0:
            raise ValueError("cutoff_hz must be positive")

    @property
    def tau_s(self) -> float:
        """Filter time constant [s]."""
        return 1.0 / (2.0 * math.pi * self.cutoff_hz)


@dataclass(frozen=True)
class Track:
    """One vehicle's estimate: the last accepted pose at ``t_s`` [s] and its filtered velocity.

    ``rejected_since_s`` is when the current run of rejections began (NaN: none);
    ``rejected`` counts every rejected pose, ``reacquired`` every fresh start after a gap
    that followed rejections. ``candidate``: the track of the current run's refused poses
    (None: none), its attitude propagated with ``rate_rad_s`` (a tumble turns steadily).
    """

    t_s: float
    position_m: Vec3
    velocity_m_s: Vec3
    quaternion_xyzw: Quat
    rejected: int = 0
    reacquired: int = 0
    rejected_since_s: float = math.nan
    candidate: Track | None = None
    rate_rad_s: Vec3 = ZERO3  # a candidate's turn rate, world frame (the estimate's: zero)


@dataclass(frozen=True)
class Update:
    """What one pose did: the new track (None: no pose accepted yet), whether the pose was
    accepted, why not (one of REASONS)."""

    track: Track | None
    accepted: bool
    reason: str = ""
    detail: str = ""


def start(t_s: float, position_m: Sequence[float], q_xyzw: Sequence[float]) -> Track:
    """A track at its first pose (zero velocity)."""
    return Track(float(t_s), _vec3(position_m), ZERO3, _quat(q_xyzw))


def update(
    settings: EstimatorSettings,
    track: Track | None,
    t_s: float,
    position_m: Sequence[float],
    q_xyzw: Sequence[float],
    others_m: Iterable[Sequence[float]] = (),
    now_s: float = math.inf,
) -> Update:
    """The track after the pose (position_m, q_xyzw) measured at ``t_s`` [s].

    ``others_m`` are the other vehicles' last positions (for telling a swap from a jump);
    ``now_s`` the caller's clock [s] (a pose stamped beyond it by ``future_s`` is refused).
    """
    pose, why = _pose(t_s, position_m, q_xyzw)
    if pose is None or t_s > now_s + settings.future_s:
        why = why or f"stamped {t_s - now_s:.3f} s ahead of the clock"
        return Update(track, False, "bad", why) if track is None else _rejected(track, "bad", why)
    t, p, q = pose
    if track is None:
        return Update(Track(t, p, ZERO3, q), True)
    others_m = [_vec3(o) for o in others_m]
    cand = track.candidate
    last_seen = track.t_s if cand is None else max(track.t_s, cand.t_s)
    if t <= last_seen:  # a repeated or reordered frame: refused, not counted
        return Update(track, False, "bad", f"stamp {t:.3f} s not after the last pose's")
    if t - last_seen > settings.max_gap_s:  # a fresh start; after rejections, a reacquisition
        if _anothers(settings, p, track.position_m, others_m):
            return _refused(settings, track, t, p, q, "swap", "another vehicle's body after a gap")
        again = track.reacquired + (not math.isnan(track.rejected_since_s))
        return Update(Track(t, p, ZERO3, q, track.rejected, again), True)
    dt = t - track.t_s
    reason, detail = _gate(settings, track, dt, p, q, others_m)
    nearer_cand = cand is not None and _score(settings, cand, t, p, q) < _score(
        settings, track, t, p, q
    )
    if not reason and nearer_cand:
        miss = math.dist(p, _predicted(track, dt))
        turn = math.degrees(rotation_angle_rad(track.quaternion_xyzw, q))
        reason = "jump" if miss > settings.slack_m else "flip"
        detail = f"nearer the refused poses' track ({miss:.3f} m, {turn:.0f} deg off)"
    if reason:
        return _refused(settings, track, t, p, q, reason, detail)
    gap = dt > settings.max_gap_s  # refused all along: the velocity starts afresh
    a = dt / (dt + settings.tau_s)
    v = ZERO3 if gap else _filtered(track, dt, p, a)
    return Update(Track(t, p, v, q, track.rejected, track.reacquired), True)


def _pose(t_s, position_m, q_xyzw) -> tuple[tuple[float, Vec3, Quat] | None, str]:
    """(t, p, unit q), or None and why it is not a pose."""
    try:
        t, p, q = float(t_s), _vec3(position_m), _quat(q_xyzw)
    except (TypeError, ValueError):
        return None, "not a pose (wrong shape)"
    if not all(math.isfinite(c) for c in (t, *p, *q)):
        return None, "not a finite pose"
    norm = math.sqrt(sum(c * c for c in q))
    if not norm > 1e-6:
        return None, "a zero quaternion"
    return (t, p, tuple(c / norm for c in q)), ""


def _filtered(track: Track, dt: float, p: Vec3, a: float) -> Vec3:
    return tuple(
        v0 + a * ((pi - p0) / dt - v0)
        for pi, p0, v0 in zip(p, track.position_m, track.velocity_m_s, strict=True)
    )


def _predicted(track: Track, dt: float) -> Vec3:
    return tuple(p0 + v0 * dt for p0, v0 in zip(track.position_m, track.velocity_m_s, strict=True))


def _score(settings, track: Track, t: float, p: Vec3, q: Quat) -> float:
    """How far the pose is from the track's prediction, in units of the gate's slack."""
    dt = t - track.t_s
    miss = math.dist(p, _predicted(track, dt)) / max(settings.slack_m, 1e-6)
    attitude = _turned(track.quaternion_xyzw, tuple(w * dt for w in track.rate_rad_s))
    return miss + rotation_angle_rad(attitude, q) / max(settings.slack_rad, 1e-6)


def _refused(settings, track: Track, t: float, p: Vec3, q: Quat, reason: str, detail: str):
    """Refused: the candidate continues if this pose is a flyable move of it (its turn rate
    measured, however fast), else starts here."""
    cand = track.candidate
    dt = t - cand.t_s if cand is not None else math.inf
    if dt <= settings.max_gap_s and _gate(settings, cand, dt, p, q, ())[0] in ("", "flip"):
        a = dt / (dt + settings.tau_s)
        rate = tuple(c / dt for c in _rotation_vector(cand.quaternion_xyzw, q))
        cand = Track(t, p, _filtered(cand, dt, p, a), q, rate_rad_s=rate)
    else:
        cand = Track(t, p, ZERO3, q)
    return _rejected(replace(track, candidate=cand), reason, detail, t)


def _rotation_vector(a: Quat, b: Quat) -> Vec3:
    """The world-frame rotation vector [rad] that turns attitude ``a`` into ``b``."""
    x, y, z, w = quat_multiply_components(b, (-a[0], -a[1], -a[2], a[3]))
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return ZERO3
    angle = 2.0 * math.atan2(s, w)
    return (x * angle / s, y * angle / s, z * angle / s)


def _turned(q: Quat, rotation: Vec3) -> Quat:
    """Attitude ``q`` turned by the world-frame rotation vector ``rotation`` [rad]."""
    angle = math.sqrt(sum(c * c for c in rotation))
    if angle < 1e-12:
        return q
    k = math.sin(angle / 2.0) / angle
    turn = (rotation[0] * k, rotation[1] * k, rotation[2] * k, math.cos(angle / 2.0))
    return quat_multiply_components(turn, q)


def _rejected(track: Track, reason: str, detail: str, t_s: float = math.nan) -> Update:
    since = track.rejected_since_s
    if math.isnan(since):
        since = t_s if math.isfinite(t_s) else track.t_s
    return Update(replace(track, rejected=track.rejected + 1, rejected_since_s=since),
                  False, reason, detail)  # fmt: skip


def _onto_other(settings, p: Vec3, others_m) -> bool:
    return any(math.dist(p, other) < settings.swap_radius_m for other in others_m)


def _anothers(settings, p: Vec3, own: Vec3, others_m) -> bool:
    """A pose off the vehicle's own last position that is on, or nearer to, another's."""
    mine = math.dist(p, own)
    return mine > settings.slack_m and (
        _onto_other(settings, p, others_m) or any(math.dist(p, o) < mine for o in others_m)
    )


def _gate(settings, track: Track, dt: float, p: Vec3, q: Quat, others_m) -> tuple[str, str]:
    step = math.dist(p, track.position_m)
    predicted = _predicted(track, dt)
    miss = math.dist(p, predicted)
    moved = f"moved {step:.3f} m in {dt * 1e3:.1f} ms"
    if _anothers(settings, p, predicted, others_m):
        return "swap", f"{moved} onto (or nearer to) another vehicle"
    allowed = 0.5 * settings.max_accel_m_s2 * dt * dt + settings.slack_m
    if miss > allowed or step > settings.max_speed_m_s * dt + settings.slack_m:
        return "jump", f"{moved} ({miss:.3f} m off the estimate)"
    turned = rotation_angle_rad(track.quaternion_xyzw, q)
    if turned > settings.max_rate_rad_s * dt + settings.slack_rad:
        return "flip", f"turned {math.degrees(turned):.0f} deg in {dt * 1e3:.1f} ms"
    return "", ""


def rotation_angle_rad(a: Sequence[float], b: Sequence[float]) -> float:
    """Angle of the rotation between attitudes ``a`` and ``b`` ([qx, qy, qz, qw]) [rad]."""
    dot = abs(sum(x * y for x, y in zip(a, b, strict=True)))
    na = math.sqrt(sum(x * x for x in a))
    nb = math.sqrt(sum(x * x for x in b))
    return 2.0 * math.acos(min(1.0, dot / (na * nb)))


def _vec3(v: Sequence[float]) -> Vec3:
    x, y, z = (float(c) for c in v)
    return (x, y, z)


def _quat(q: Sequence[float]) -> Quat:
    x, y, z, w = (float(c) for c in q)
    return (x, y, z, w)


@dataclass(frozen=True)
class VelocityEstimate:
    """Filtered velocity [m/s] (world) of one body from its last position [m] at t_s [s].

    The result of :class:`VelocityEstimator`.
    """

    t_s: float
    position_m: Vec3
    velocity_m_s: Vec3


class VelocityEstimator:
    """The velocity filter of :func:`update` alone, with the gate open (the sensor model's
    tests measure the filter's lag and noise with it)."""

    def __init__(self, cutoff_hz: float, max_gap_s: float = 0.5) -> None:
        inf = math.inf
        self.settings = EstimatorSettings(
            cutoff_hz, max_gap_s, max_speed_m_s=inf, max_accel_m_s2=inf, max_rate_rad_s=inf
        )
        self.tau_s = self.settings.tau_s
        self.max_gap_s = max_gap_s

    def update(
        self, previous: VelocityEstimate | None, t_s: float, position_m: Sequence[float]
    ) -> VelocityEstimate:
        track = None
        if previous is not None:
            track = Track(previous.t_s, previous.position_m, previous.velocity_m_s, (0, 0, 0, 1.0))
        out = update(self.settings, track, t_s, position_m, (0.0, 0.0, 0.0, 1.0))
        if not out.accepted:
            return previous
        t = out.track
        return VelocityEstimate(t.t_s, t.position_m, t.velocity_m_s)
