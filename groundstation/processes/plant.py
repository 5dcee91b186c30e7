"""The mock-plant process: the simulated world, integrated in real time.

It binds the dry-run's fake-air sockets (drivers.radio.plant_wire) in the run's socket
directory. Every packet a vehicle's emulated radio received through the fake dongle arrives
on the uplink as raw CRTP bytes, stamped with the flight time it reached the vehicle; it goes
through that vehicle's command channel (models.plant.link: latency and jitter; the losses
happen at the dongle, where cflib sees them as missing acknowledgements and resends) and is
then handed, in order, to the simulated firmware, which decodes it itself (legacy setpoints,
parameter writes, emergency stops and their watchdog, ...). The vehicles boot as a fresh
firmware does: roll and pitch in angle mode until the ground writes the rate-mode parameters.

The loop steps the plant to every delivery and to every mocap capture, publishes the mocap
sensor model's frames (noise, occlusion) on the bus when they become available (after the
sensor latency) and, at every capture, each vehicle's log variables on the telemetry socket
(the emulators' log blocks read them). Plant time 0 is the flight time the loop starts; the
world keeps pace with the flight clock: the loop sleeps until a packet arrives or the next
thing falls due, then steps to the present (catching up in one go after a stall).

Its flight log holds the true states (source ``plant``) at the mocap rate and the plant's
events (collisions, watchdogs, emergency stops, tumble, ...), which it also publishes.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path

from drivers.radio.plant_wire import PlantSockets
from groundstation import compose
from groundstation.bus.subscriber import wait_readable
from groundstation.messages import MocapFrame
from groundstation.processes.common import ProcessContext, main_of
from models.plant.firmware_log import FirmwareLog
from models.plant.firmware_toc import boot_params
from models.plant.firmware_wire import CrtpPacket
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
        turned = [config.vehicles[n].mocap_body for n in config.plant.mocap.misaligned]
        self.sensor = MocapSensor(config.plant.mocap, bodies, seed=seed, misaligned=turned)
        delay_only = dataclasses.replace(config.plant.radio, loss_probability=0.0)
        self.channels = {
            n: CommandChannel(delay_only, seed=seed, stream=i) for i, n in enumerate(self.names)
        }
        self.links = {n: ch.initial_state() for n, ch in self.channels.items()}
        self.state = self.plant.initial_state(params=boot_params())
        self.mocap = self.sensor.initial_state()
        self.log = FirmwareLog(len(self.names), config.plant.firmware)
        self.offset_s = offset_s
        self.captured: list[tuple[float, object]] = []
        self.telemetry: list[tuple[str, dict]] = []

    def send(self, vehicle: str, t_s: float, packet: CrtpPacket) -> None:
        """A packet that reached ``vehicle``'s radio at t_s (flight time)."""
        ch = self.channels.get(vehicle)
        if ch is not None:
            self.links[vehicle] = ch.send(self.links[vehicle], t_s - self.offset_s, packet)

    def next_due_s(self) -> float:
        """Flight time of the next thing to do: a packet delivery or a frame to publish."""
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
                    due[n] = [a.item for a in arrived]
            if due:
                self.state, ev = self.plant.step(self.state, due, self.state.t_s)
                events += ev
            if capture <= t_next:
                truth = self.plant.true_states(self.state)
                self.mocap = self.sensor.capture(self.mocap, t_next, truth)
                self.captured.append((t_next + self.offset_s, truth))
                z, hl = self.state.z, self.state.hl
                for i, name in enumerate(self.names):
                    values = self.log.values(z[i], i, t_next, hl[i])
                    values["t_s"] = t_next + self.offset_s
                    self.telemetry.append((name, values))
            if t_next >= target:
                break
        self.mocap, frames = self.sensor.due(self.mocap, target)
        return events, frames


class PlantThread(threading.Thread):
    """The plant process's loop in a thread of another process (bench tools, tests): binds
    the fake-air sockets in ``ipc_dir``, flies the world on ``clock`` (flight time, s) and
    publishes telemetry; no bus, no frames, no flight log. Thread-safe reads:
    :meth:`true_state` and ``events`` (appended to)."""

    def __init__(self, config, ipc_dir: Path, clock) -> None:
        super().__init__(name="plant", daemon=True)
        self.air = PlantSockets(ipc_dir)
        self.world = World(config, offset_s=0.0)
        self.clock = clock
        self.events: list = []
        self._lock = threading.Lock()
        self._running = True

    def run(self) -> None:
        while self._running:
            with self._lock:
                for vehicle, t_s, header, payload in self.air.receive_all():
                    packet = CrtpPacket(header >> 4, header & 0x03, payload)
                    self.world.send(vehicle, t_s, packet)
                events, _ = self.world.advance(self.clock())
                telemetry, self.world.telemetry = self.world.telemetry, []
                self.world.captured.clear()
            self.events += events
            for name, values in telemetry:
                self.air.publish(name, values)
            time.sleep(0.001)

    def true_state(self, vehicle: str):
        """The vehicle's true 13-state [p, v, q xyzw, w] now."""
        with self._lock:
            return self.world.plant.true_state(self.world.state, vehicle)

    def firmware_mode(self, vehicle: str) -> str:
        with self._lock:
            return self.world.plant.firmware_mode(self.world.state, vehicle)

    def stop(self) -> None:
        self._running = False
        self.join(5.0)
        self.air.close()


def _frame_message(frame, offset_s: float, seq: int) -> MocapFrame:
    return MocapFrame(
        t_s=frame.t_s + offset_s,
        seq=seq,
        bodies=tuple(b.name for b in frame.bodies),
        positions_m=tuple(c for b in frame.bodies for c in b.position_m),
        quaternions_xyzw=tuple(c for b in frame.bodies for c in b.quaternion_xyzw),
    )


def socket_dir(ctx: ProcessContext) -> Path:
    """The run's socket directory (bus.ipc_dir, else --ipc-dir)."""
    directory = ctx.config.bus.ipc_dir or ctx.args.ipc_dir
    if directory is None:
        raise ValueError("the plant's fake-air sockets need a socket directory (--ipc-dir)")
    return Path(directory)


def main(ctx: ProcessContext) -> None:
    air = PlantSockets(socket_dir(ctx), ctx.bus.context)
    world = World(ctx.config, offset_s=max(ctx.clock.now(), 0.0))
    ctx.ready()
    try:
        while ctx.running:
            wait_s = min(max(world.next_due_s() - ctx.clock.now(), MIN_WAIT_S), MAX_WAIT_S)
            if wait_readable(air.pull, wait_s):
                for vehicle, t_s, header, payload in air.receive_all():
                    world.send(vehicle, t_s, CrtpPacket(header >> 4, header & 0x03, payload))
            events, frames = world.advance(ctx.clock.now())
            for frame in frames:
                ctx.pub.publish(_frame_message(frame, world.offset_s, ctx.pub.seq()))
            for t_s, truth in world.captured:
                for i, name in enumerate(world.names):
                    ctx.log.append_state_vector(t_s, name, truth[i], source="plant")
            world.captured.clear()
            for name, values in world.telemetry:
                air.publish(name, values)
            world.telemetry.clear()
            for e in events:
                ctx.event(e.kind, e.vehicle, f"t_plant={e.t_s:.3f} s: {e.detail}")
            if air.malformed:
                ctx.event("bad_frame", "", f"{air.malformed} malformed fake-air frames")
                air.malformed = 0
            ctx.heartbeat()
    finally:
        air.close()


if __name__ == "__main__":
    main_of("plant", main)
