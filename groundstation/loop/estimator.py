"""The ground's state estimate of one vehicle from motion-capture poses, with the outlier gate.

Pure: explicit state in, state out, time as an argument (no clocks, no sockets). The mocap
process and the in-process simulator both call :func:`update` once per frame in which the
vehicle's rigid body is present.

Velocity is not measured: it is the backward difference of positions through a first-order
low-pass filter, ``v_k = v_{k-1} + a (dp / dt - v_{k-1})`` with ``a = dt / (dt + tau)`` and
``tau = 1 / (2 pi cutoff_hz)``; ``dt`` is the time between the poses actually accepted, so
occlusions lengthen it. The first pose, and the first after a gap longer than ``max_gap_s``,
give zero velocity.

The **outlier gate** rejects a pose no Crazyflie can fly, measured against the last accepted
pose ``dt`` seconds earlier:

- ``jump``: the position is further than ``a_max dt^2 / 2 + slack_m`` from where the last
  estimate (position + velocity x dt) puts it, or implies a speed above ``max_speed_m_s``
  (the envelope grows with dt: after an occlusion a larger move is flyable);
- ``swap``: a pose off the estimate that lands within ``swap_radius_m`` of another vehicle's
  last position, or nearer to it than to the estimate (two rigid bodies exchanged by the
  mocap system; the caller passes the others' positions), whatever the time since the last
  pose;
- ``flip``: the attitude turned by more than ``max_rate_rad_s dt + slack_rad`` (a symmetric
  marker set solved the wrong way round).

A rejected pose leaves the estimate unchanged and is counted; the caller publishes the
vehicle as unseen (``valid = False``). A gate that kept rejecting would lock the estimate
out forever if the last accepted pose was the wrong one, so after ``reacquire_s`` of
rejections the next pose is accepted as a fresh start (zero velocity, counted in
``reacquired``). By then the supervisor's staleness rule has already acted. A swapped body
is never reacquired: neither a swap, nor (after rejections or a gap) a pose nearer another
vehicle's last position than the vehicle's own: it is the other vehicle's body (which moves
on from where it was last accepted, so the swap test alone lets it through after a while),
and a track restarted on it flies the vehicle on the other's state (in the fault matrix a 1
s swap in the two-stack so made the top vehicle climb 0.5-0.7 m). The vehicle stays unseen,
as an occluded one, until a pose nearer its own last position comes.

Quaternions are ``[qx, qy, qz, qw]`` (body to world); positions world frame [m].
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class EstimatorSettings:
    """Filter and gate constants.

    ``max_speed_m_s``: no Crazyflie 2.1 flies 10 m/s (a vehicle cut at the geofence ceiling of
    2 m hits the floor at 6.3 m/s). ``max_accel_m_s2``: 4 x 0.18 N (thrust upgrade kit,
    crazyflie-firmware platform_defaults_cf2.h THRUST_MAX) on 34 g is 21 m/s^2, plus gravity
    when cut: 31 m/s^2, rounded up to 40. ``max_rate_rad_s``: the BMI088 gyro's 2000 deg/s
    range (35 rad/s). ``slack_m`` / ``slack_rad``: mocap noise and the filter lag of the
    velocity over one frame. ``swap_radius_m``: closer than half a body length to another
    vehicle's last position.
    """

    cutoff_hz: float = 20.0
    max_gap_s: float = 0.5
    max_speed_m_s: float = 10.0
    max_accel_m_s2: float = 40.0
    max_rate_rad_s: float = 35.0
    slack_m: float = 0.03
    slack_rad: float = 0.1
    swap_radius_m: float = 0.05
    reacquire_s: float = 0.5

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
    ``rejected`` counts every rejected pose, ``reacquired`` every fresh start after
    ``reacquire_s`` of rejections.
    """

    t_s: float
    position_m: Vec3
    velocity_m_s: Vec3
    quaternion_xyzw: Quat
    rejected: int = 0
    reacquired: int = 0
    rejected_since_s: float = math.nan


@dataclass(frozen=True)
class Update:
    """What one pose did: the new track, whether the pose was accepted, why not."""

    track: Track
    accepted: bool
    reason: str = ""  # "", "jump", "swap" or "flip"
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
) -> Update:
    """The track after the pose (position_m, q_xyzw) measured at ``t_s`` [s].

    ``others_m`` are the other vehicles' last positions (for telling a swap from a jump).
    """
    p, q = _vec3(position_m), _quat(q_xyzw)
    if track is None:
        return Update(Track(float(t_s), p, ZERO3, q), True)
    others_m = [_vec3(o) for o in others_m]
    if t_s - track.t_s > settings.max_gap_s:  # a fresh start; after rejections, a reacquisition
        if _anothers(settings, p, track.position_m, others_m):
            return _rejected(track, t_s, "swap", "another vehicle's body after a gap")
        again = track.reacquired + (not math.isnan(track.rejected_since_s))
        return Update(Track(float(t_s), p, ZERO3, q, track.rejected, again), True)
    dt = t_s - track.t_s
    if dt <= 0.0:
        return Update(track, False, "", "not newer than the last pose")
    reason, detail = _gate(settings, track, dt, p, q, others_m)
    if reason:
        since = track.rejected_since_s
        anothers = reason == "swap" or _anothers(settings, p, track.position_m, others_m)
        if not anothers and not math.isnan(since) and t_s - since >= settings.reacquire_s:
            fresh = Track(float(t_s), p, ZERO3, q, track.rejected, track.reacquired + 1)
            return Update(fresh, True, reason, f"{detail}; reacquired after {t_s - since:.2f} s")
        return _rejected(track, t_s, reason, detail)
    a = dt / (dt + settings.tau_s)
    v = tuple(
        v0 + a * ((pi - p0) / dt - v0)
        for pi, p0, v0 in zip(p, track.position_m, track.velocity_m_s, strict=True)
    )
    return Update(Track(float(t_s), p, v, q, track.rejected, track.reacquired), True)


def _rejected(track: Track, t_s: float, reason: str, detail: str) -> Update:
    since = t_s if math.isnan(track.rejected_since_s) else track.rejected_since_s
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
    predicted = tuple(
        p0 + v0 * dt for p0, v0 in zip(track.position_m, track.velocity_m_s, strict=True)
    )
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
