"""The mock-plant process: the simulated world, integrated in real time.

It receives the mock radio links' setpoints (LinkSetpoint, stamped with the time they left a
radio process), passes each through that vehicle's command channel model (latency, jitter,
loss: models.plant.link), steps the plant to every delivery and to every mocap capture, and
publishes the mocap sensor model's frames (noise, occlusion) when they become available
(after the sensor latency). Plant time 0 is the flight time the loop starts; the world then
keeps pace with the flight clock: the loop sleeps until the next setpoint arrives or the next
thing falls due (a delivery, a frame) and then steps to the present (catching up in one go
after a stall).

Its flight log holds the true states (source ``plant``) at the mocap rate and the plant's
events (collisions, watchdog, tumble, ...), which it also publishes as FlightEvents.
"""

from __future__ import annotations

from drivers.radio.setpoint import Setpoint
from groundstation import compose
from groundstation.bus import topics
from groundstation.bus.zmq_bus import wait_readable
from groundstation.messages import LinkSetpoint, MocapFrame
from groundstation.processes.common import ProcessContext, main_of
from models.plant.link import CommandChannel
from models.plant.sensors import MocapSensor

MAX_WAIT_S = 0.01
MIN_WAIT_S = 0.0002  # never spin (this process may run with real-time priority)


class World:
    """The plant, its sensor and its links, advanced to flight times (plant time + offset)."""

    def __init__(self, config, offset_s: float) -> None:
        self.plant = compose.build_plant(config)
        self.names = list(self.plant.names)
        bodies = [config.vehicles[n].mocap_body for n in self.names]
        seed = config.plant.seed
        self.sensor = MocapSensor(config.plant.mocap, bodies, seed=seed)
        self.channels = {
            n: CommandChannel(config.plant.radio, seed=seed, stream=i)
            for i, n in enumerate(self.names)
        }
        self.links = {n: ch.initial_state() for n, ch in self.channels.items()}
        self.state = self.plant.initial_state()
        self.mocap = self.sensor.initial_state()
        self.offset_s = offset_s
        self.captured: list[tuple[float, object]] = []

    def send(self, msg: LinkSetpoint) -> None:
        """A setpoint put on its vehicle's link at msg.t_s (flight time)."""
        sp = Setpoint(msg.roll_deg_s, msg.pitch_deg_s, msg.yawrate_deg_s, msg.thrust_counts)
        ch = self.channels.get(msg.vehicle)
        if ch is not None:
            self.links[msg.vehicle] = ch.send(self.links[msg.vehicle], msg.t_s - self.offset_s, sp)

    def next_due_s(self) -> float:
        """Flight time of the next thing to do: a setpoint arrival or a frame to publish."""
        arrival = min(ch.next_arrival_s(self.links[n]) for n, ch in self.channels.items())
        pending = min((f.available_s for f in self.mocap.pending), default=float("inf"))
        uncaptured = self.sensor.next_capture_s(self.mocap) + self.sensor.settings.latency_s
        return min(arrival, pending, uncaptured) + self.offset_s

    def advance(self, t_flight: float) -> tuple[list, list]:
        """Step to ``t_flight``; returns (plant events, mocap frames now available)."""
        target = t_flight - self.offset_s
        events: list = []
        for _ in range(10_000):
            arrival = min(ch.next_arrival_s(self.links[n]) for n, ch in self.channels.items())
            capture = self.sensor.next_capture_s(self.mocap)
            t_next = min(target, arrival, capture)
            if t_next < self.state.t_s:
                t_next = self.state.t_s
            self.state, ev = self.plant.step(self.state, {}, t_next)
            events += ev
            due = {}
            for n, ch in self.channels.items():
                self.links[n], arrived = ch.deliver(self.links[n], t_next)
                if arrived:
                    due[n] = arrived[-1].item
            if due:
                self.state, ev = self.plant.step(self.state, due, self.state.t_s)
                events += ev
            if capture <= t_next:
                truth = self.plant.true_states(self.state)
                self.mocap = self.sensor.capture(self.mocap, t_next, truth)
                self.captured.append((t_next + self.offset_s, truth))
            if t_next >= target:
                break
        self.mocap, frames = self.sensor.due(self.mocap, target)
        return events, frames


def _frame_message(frame, offset_s: float, seq: int) -> MocapFrame:
    return MocapFrame(
        t_s=frame.t_s + offset_s,
        seq=seq,
        bodies=tuple(b.name for b in frame.bodies),
        positions_m=tuple(c for b in frame.bodies for c in b.position_m),
        quaternions_xyzw=tuple(c for b in frame.bodies for c in b.quaternion_xyzw),
    )


def main(ctx: ProcessContext) -> None:
    sub = ctx.bus.subscriber(topics.stream_prefix("setpoint"), expect=LinkSetpoint)
    world = World(ctx.config, offset_s=max(ctx.clock.now(), 0.0))
    ctx.ready()
    while ctx.running:
        wait_s = min(max(world.next_due_s() - ctx.clock.now(), MIN_WAIT_S), MAX_WAIT_S)
        if wait_readable(sub.socket, wait_s):
            for msg in sub.drain():
                world.send(msg)
        events, frames = world.advance(ctx.clock.now())
        for frame in frames:
            ctx.pub.publish(_frame_message(frame, world.offset_s, ctx.pub.seq()))
        for t_s, truth in world.captured:
            for i, name in enumerate(world.names):
                ctx.log.append_state_vector(t_s, name, truth[i], source="plant")
        world.captured.clear()
        for e in events:
            ctx.event(e.kind, e.vehicle, f"t_plant={e.t_s:.3f} s: {e.detail}")
        ctx.heartbeat()


if __name__ == "__main__":
    main_of("plant", main)
