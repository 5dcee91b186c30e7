"""Receiving from the bus under hostile input: every frame is checked before it is kept.

A frame is dropped and counted when it is not a frame (no topic, incarnation and counter),
when the codec refuses it (``malformed``), when its content does not belong on its topic
(``misplaced``), or when it repeats or goes back on its publisher's sequence (``replayed``):
within one incarnation of a publisher (a random id it draws when it is made; a restarted
process is a new incarnation, so its count starting again is no replay) the counter of a
topic's frames only grows, as ZeroMQ delivers one publisher's frames in order (a replayed
frame repeats its counter). Receiving never raises for bad input.

A latest-value subscriber (``latest=True``) keeps only the newest *valid* message: it queues
every frame and takes the newest that passes the checks, so a malformed or replayed frame
never displaces a good one (ZeroMQ's CONFLATE would keep whatever frame came last).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import zmq

from groundstation import codec
from groundstation.bus import topics
from groundstation.messages import Message

INCARNATIONS_KEPT = 8
"""Incarnations remembered per topic: a frame replayed from any of them is recognised."""


@dataclass
class DropCounts:
    """What a subscriber received and what it dropped, cumulative."""

    received: int = 0
    malformed: int = 0
    misplaced: int = 0
    replayed: int = 0
    last_reason: str = ""

    @property
    def dropped(self) -> int:
        return self.malformed + self.misplaced + self.replayed


def wait_readable(socket: zmq.Socket, timeout_s: float) -> bool:
    """True when ``socket`` has a frame within ``timeout_s`` [s]. zmq polls in whole
    milliseconds (a shorter timeout would return at once and make a caller spin), so the
    sub-millisecond remainder is slept."""
    if timeout_s <= 0.0:
        return bool(socket.poll(0))
    whole_ms = int(timeout_s * 1000.0)
    if whole_ms and socket.poll(whole_ms):
        return True
    rest = timeout_s - whole_ms / 1000.0
    if rest > 0.0:
        time.sleep(rest)
    return bool(socket.poll(0))


class Subscriber:
    """Receives valid messages of the subscribed topic prefixes; drops and counts the rest.

    ``expect`` narrows what is valid (e.g. VehicleState). With ``latest`` :meth:`recv`
    returns the newest valid message queued (the older ones are skipped).
    """

    def __init__(
        self,
        socket: zmq.Socket,
        prefixes: Sequence[bytes],
        expect: type[Message],
        latest: bool = False,
    ) -> None:
        self.socket = socket
        self.prefixes = tuple(prefixes)
        self.expect = expect
        self.latest = latest
        self.counts = DropCounts()
        self._seq: dict[bytes, OrderedDict[bytes, int]] = {}  # topic -> incarnation -> counter

    def _accept(self, data: bytes) -> Message | None:
        self.counts.received += 1
        parts = topics.split(data)
        if parts is None:
            return self._drop("malformed", "frame without a topic and incarnation")
        head, incarnation, counter, payload = parts
        try:
            msg = codec.decode(payload, self.expect)
        except codec.DecodeError as exc:
            return self._drop("malformed", str(exc))
        try:
            expected_topic = topics.topic_of(msg)
        except topics.TopicError as exc:
            return self._drop("misplaced", str(exc))
        if expected_topic != head:
            return self._drop("misplaced", f"{type(msg).__name__} on topic {head!r}")
        seen = self._seq.setdefault(head, OrderedDict())
        last = seen.get(incarnation)
        if last is not None and counter <= last:
            return self._drop("replayed", f"frame {counter} after {last} on {head!r}")
        seen[incarnation] = counter
        seen.move_to_end(incarnation)
        if len(seen) > INCARNATIONS_KEPT:
            seen.popitem(last=False)
        return msg

    def _drop(self, kind: str, reason: str) -> None:
        setattr(self.counts, kind, getattr(self.counts, kind) + 1)
        self.counts.last_reason = reason[:200]
        return None

    def recv(self, timeout_ms: float = 0.0) -> Message | None:
        """The next valid message (the newest, for a latest-value subscriber), waiting up to
        ``timeout_ms`` for one; None if none."""
        deadline = time.monotonic() + timeout_ms / 1000.0
        while True:
            if self.latest:
                msg = self.newest()
                if msg is not None:
                    return msg
            else:
                try:
                    msg = self._accept(self.socket.recv(zmq.NOBLOCK))
                except zmq.Again:
                    pass
                else:
                    if msg is not None:
                        return msg
                    continue
            remaining_s = deadline - time.monotonic()
            if remaining_s <= 0 or not wait_readable(self.socket, remaining_s):
                return None

    def newest(self, limit: int = 100_000) -> Message | None:
        """The newest valid message among the frames queued now (None: none valid).

        Frames are taken off the socket without decoding; the newest is decoded, and an
        older one only when every newer one is refused, so a malformed newest frame never
        hides the good one before it, and decoding costs one frame per call in the normal
        case. Frames refused on the way are counted like any other drop."""
        frames = []
        for _ in range(limit):
            try:
                frames.append(self.socket.recv(zmq.NOBLOCK))
            except zmq.Again:
                break
        for tried, data in enumerate(reversed(frames), start=1):
            msg = self._accept(data)
            if msg is not None:
                self.counts.received += len(frames) - tried  # older frames, not decoded
                return msg
        return None

    def drain(self, limit: int = 100_000) -> list[Message]:
        """Every valid message already queued (up to ``limit`` frames), oldest first."""
        out = []
        for _ in range(limit):
            try:
                data = self.socket.recv(zmq.NOBLOCK)
            except zmq.Again:
                break
            msg = self._accept(data)
            if msg is not None:
                out.append(msg)
        return out


class Readable:
    """Which of a set of subscribers have frames queued: one poll for all of them (cheaper
    than trying each socket, which raises zmq.Again for every empty one)."""

    def __init__(self, subscribers: Sequence[Subscriber]) -> None:
        self.poller = zmq.Poller()
        for sub in subscribers:
            self.poller.register(sub.socket, zmq.POLLIN)

    def now(self) -> set:
        """The sockets with a frame queued now."""
        return {sock for sock, _ in self.poller.poll(0)}
