"""The motion-capture process: frames from the configured source -> one VehicleState per
vehicle on the bus.

``t_s`` of a published state is the flight time the frame reached this process (the
ground's time stamp: what a real system knows). Velocity is not measured: it is the
filtered finite difference of positions (models.plant.sensors.VelocityEstimator, cut-off
``plant.mocap.velocity_cutoff_hz``) over the source's frame times. A vehicle missing from a
frame (occluded) is published with ``valid = False`` and its last estimate. States are logged
with source ``mocap``.
"""

from __future__ import annotations

from drivers import registry
from drivers.mocap.base import pose_xyzw
from groundstation.messages import VehicleState
from groundstation.processes.common import ProcessContext, main_of
from models.plant.sensors import VelocityEstimator

WAIT_S = 0.05
ZERO3 = (0.0, 0.0, 0.0)


class StateEstimator:
    """Per-vehicle velocity filter and last estimate, from libmotioncapture-shaped frames."""

    def __init__(self, bodies: dict[str, str], cutoff_hz: float) -> None:
        self.vehicle_of = {body: vehicle for vehicle, body in bodies.items()}
        self.filter = VelocityEstimator(cutoff_hz)
        self.velocity: dict = dict.fromkeys(bodies)
        self.last: dict[str, tuple] = {}
        self.seen: set[str] = set()

    def frame(self, rigid_bodies: dict, frame_time_s: float) -> list[tuple]:
        """(vehicle, position, velocity, quaternion xyzw, valid) for every vehicle."""
        out = []
        for body, rb in rigid_bodies.items():
            vehicle = self.vehicle_of.get(body)
            if vehicle is None:
                continue
            position, q = pose_xyzw(rb)
            est = self.filter.update(self.velocity[vehicle], frame_time_s, position)
            self.velocity[vehicle] = est
            self.last[vehicle] = (position, est.velocity_m_s, q)
            self.seen.add(vehicle)
            out.append((vehicle, position, est.velocity_m_s, q, True))
        for vehicle in self.velocity:
            if vehicle not in self.seen and vehicle in self.last:
                out.append((vehicle, *self.last[vehicle], False))
        self.seen.clear()
        return out


def main(ctx: ProcessContext) -> None:
    cfg = ctx.config
    bodies = {v: cfg.vehicles[v].mocap_body for v in cfg.vehicle_names}
    source = registry.mocap_source(cfg, registry.EdgeContext(ctx.bus, ctx.pub, ctx.clock))
    estimator = StateEstimator(bodies, cfg.plant.mocap.velocity_cutoff_hz)
    ctx.ready()
    try:
        while ctx.running:
            ctx.heartbeat()
            if not source.wait_for_next_frame(WAIT_S):
                continue
            now = max(ctx.clock.now(), 0.0)
            for vehicle, p, v, q, valid in estimator.frame(
                source.rigid_bodies, source.frame_time_s
            ):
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
                    )
                )
                if valid:
                    ctx.log.append_state(now, vehicle, p, v, q, ZERO3, source="mocap")
    finally:
        source.close()


if __name__ == "__main__":
    main_of("mocap", main)
