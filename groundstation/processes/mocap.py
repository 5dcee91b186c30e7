"""The motion-capture process: frames from the configured source -> one VehicleState per
vehicle on the bus, and the source's health a few times per second.

``t_s`` of a published state is the flight time the frame reached this process (the
ground's time stamp: what a real system knows). Rigid bodies map to vehicles by each
vehicle's ``mocap_body``; the rotation is converted from libmotioncapture's scalar-first to
``[qx, qy, qz, qw]`` at the edge (drivers.mocap.base.pose_xyzw). The state estimate (filtered
velocity, outlier gate) is groundstation.loop.estimator over the source's frame times. A
vehicle whose body is missing (occluded) or whose pose the gate rejected (a jump, swap or
flip no Crazyflie can fly, or not a pose) is published with ``valid = False``, its last
estimate and why (``refused``: the supervisor counts refused flips as tumble evidence); the
first rejection of a run is an event. ``MocapHealth`` (frame rate,
occluded fraction and rejected poses per vehicle, over the last second) goes out every
HEALTH_PERIOD_S. States are logged with source ``mocap``. The source is closed on exit (a
libmotioncapture source kills its connection process). A source that cannot connect ends the
process with one logged line naming the system and host (exit status 1, heartbeat failed).

A hot standby (``mocap-standby``, groundstation.processes.standby) waits beside it, fully
imported, on the motion capture's lock, and opens the source the moment the active process
dies: the mock's frames come over the bus at once; a libmotioncapture source adds its
connection time. A mocap process restarted from nothing took 0.4 s on a quiet machine and
1.9 s under the dry-run's load, past the link guards' 0.6 s blind window.
"""

from __future__ import annotations

import logging
import math

from drivers import registry
from drivers.mocap.base import MocapError, pose_xyzw
from groundstation.bus import topics
from groundstation.loop import estimator as est
from groundstation.messages import MocapFrame, VehicleState
from groundstation.processes.common import ProcessContext, main_of
from groundstation.processes.standby import hold_the_lock
from groundstation.safety import mocap_health

log = logging.getLogger(__name__)

WAIT_S = 0.05
HEALTH_PERIOD_S = 0.25
HEALTH_WINDOW_S = 1.0
ZERO3 = (0.0, 0.0, 0.0)


def estimator_settings(cfg) -> est.EstimatorSettings:
    """The estimator of a config: the gate of ``[mocap.gate]``, the plant's filter cut-off."""
    g = cfg.mocap.gate
    return est.EstimatorSettings(
        cutoff_hz=cfg.plant.mocap.velocity_cutoff_hz,
        max_speed_m_s=g.max_speed_m_s,
        max_accel_m_s2=g.max_accel_m_s2,
        max_rate_rad_s=g.max_rate_rad_s,
        slack_m=g.slack_m,
        slack_rad=g.slack_rad,
        swap_radius_m=g.swap_radius_m,
        future_s=g.future_s,
    )


class StateEstimator:
    """Every vehicle's track, from libmotioncapture-shaped frames (bodies: vehicle -> body)."""

    def __init__(
        self, bodies: dict[str, str], cutoff_hz: float, settings: est.EstimatorSettings = None
    ) -> None:
        self.vehicle_of = {body: vehicle for vehicle, body in bodies.items()}
        self.vehicles = tuple(bodies)
        self.settings = settings or est.EstimatorSettings(cutoff_hz=cutoff_hz)
        self.tracks: dict[str, est.Track | None] = dict.fromkeys(bodies)
        self.events: list[tuple[str, str, str]] = []  # (kind, vehicle, detail) of the last frame
        self.missing: list[str] = []  # vehicles whose body the last frame lacked

    def rejected(self) -> tuple[int, ...]:
        """Poses the gate rejected so far, per vehicle."""
        return tuple(t.rejected if t is not None else 0 for t in self.tracks.values())

    def frame(self, rigid_bodies: dict, frame_time_s: float, now_s: float = math.inf) -> list:
        """(vehicle, position, velocity, quaternion xyzw, valid, refused) for every vehicle
        with a track; ``now_s``: the flight clock (a pose stamped ahead of it is refused)."""
        last = {v: t.position_m for v, t in self.tracks.items() if t is not None}
        seen = {}
        for body, rb in rigid_bodies.items():
            vehicle = self.vehicle_of.get(body)
            if vehicle is not None:
                seen[vehicle] = pose_xyzw(rb)
        out, self.events, self.missing = [], [], []
        for vehicle in self.vehicles:
            track = self.tracks[vehicle]
            if vehicle not in seen:
                self.missing.append(vehicle)
                if track is not None:
                    out.append(_row(vehicle, track, False))
                continue
            p, q = seen[vehicle]
            others = [pos for v, pos in last.items() if v != vehicle]
            up = est.update(self.settings, track, frame_time_s, p, q, others, now_s)
            self.tracks[vehicle] = up.track
            if up.reason and (track is None or math.isnan(track.rejected_since_s)):
                self.events.append((f"mocap_{up.reason}", vehicle, up.detail))
            if up.track is not None:
                out.append(_row(vehicle, up.track, up.accepted, "" if up.accepted else up.reason))
        return out


def _row(vehicle: str, track: est.Track, valid: bool, refused: str = "") -> tuple:
    return (vehicle, track.position_m, track.velocity_m_s, track.quaternion_xyzw, valid, refused)


def main(ctx: ProcessContext) -> None:
    cfg = ctx.config
    bodies = {v: cfg.vehicles[v].mocap_body for v in cfg.vehicle_names}
    lock, took_over = hold_the_lock(ctx, "mocap")
    if not ctx.running:
        return
    if took_over:
        ctx.event("standby_took_over", "", f"{ctx.name} took the motion capture")
    try:
        frames = None
        if cfg.mocap.source == "mock":  # the plant's frames, read for the mock source
            frames = ctx.bus.subscriber(topics.exact("frame"), latest=True, expect=MocapFrame)
        edge = registry.EdgeContext(ctx.bus, ctx.pub, ctx.clock, ctx.args.ipc_dir, frames)
        source = registry.mocap_source(cfg, edge)
    except MocapError as exc:  # one line naming the system and host, no traceback
        log.error("mocap: %s", exc)
        ctx.event("mocap_connect_failed", "", str(exc))
        ctx.heartbeat("failed", force=True)
        raise SystemExit(1) from None
    estimator = StateEstimator(bodies, cfg.plant.mocap.velocity_cutoff_hz, estimator_settings(cfg))
    window = mocap_health.FrameWindow(HEALTH_WINDOW_S)
    counted, last_health = 0, -math.inf
    ctx.ready()
    try:
        while ctx.running:
            ctx.heartbeat()
            got = source.wait_for_next_frame(WAIT_S)
            now = max(ctx.clock.now(), 0.0)
            if got:
                rows = estimator.frame(source.rigid_bodies, source.frame_time_s, now)
                _publish(ctx, now, rows)
                for kind, vehicle, detail in estimator.events:
                    ctx.event(kind, vehicle, detail)
                total = getattr(source, "frames_total", counted + 1)
                window = mocap_health.record(window, now, total - counted, estimator.missing)
                counted = total
            if now - last_health >= HEALTH_PERIOD_S:
                last_health = now
                ctx.pub.publish(
                    mocap_health.health_message(
                        window,
                        now,
                        ctx.pub.seq(),
                        cfg.mocap.source,
                        estimator.vehicles,
                        estimator.rejected(),
                    )
                )
    finally:
        lock.loop_ended()
        source.close()
        lock.close()


def _publish(ctx: ProcessContext, now: float, rows) -> None:
    for vehicle, p, v, q, valid, refused in rows:
        ctx.pub.publish(
            VehicleState(
                t_s=now,
                seq=ctx.pub.seq(),
                vehicle=vehicle,
                source="mocap",
                position_m=p,
                velocity_m_s=v,
                quaternion_xyzw=q,
                body_rates_rad_s=ZERO3,
                valid=valid,
                refused=refused,
            )
        )
        if valid:
            ctx.log.append_state(now, vehicle, p, v, q, ZERO3, source="mocap")


if __name__ == "__main__":
    main_of("mocap", main)
