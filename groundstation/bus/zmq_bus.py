"""The ZeroMQ bus: a PUB/SUB forwarder, publishers and (conflating) subscribers.

Topology: one forwarder (the bus process) binds an XSUB socket, where every publisher
connects, and an XPUB socket, where every subscriber connects; ``zmq.proxy_steerable`` moves
frames between them in C. Processes therefore need only the two endpoints of the config
(``ipc://<dir>/pub`` and ``/sub`` on one host, ``tcp://host:base_port`` and ``base_port + 1``
across machines), may start in any order, and a radio process on a second computer connects
like any other. Subscriptions travel upstream, so publishers send only what someone wants.

Frames are single-part: ``topic + b" " + incarnation + counter + b" " + codec payload``
(groundstation.bus.topics). Every publisher draws a random incarnation id when it is made
and counts the frames it publishes; every received frame is checked before it is kept
(groundstation.bus.subscriber): malformed, misplaced and replayed or out-of-order frames are
counted and dropped, and a latest-value subscriber keeps the newest valid message (no
ZeroMQ CONFLATE, which keeps whatever frame came last, good or not). Receiving never raises
for bad input.
"""

from __future__ import annotations

import itertools
import logging
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import zmq

from groundstation import codec
from groundstation.bus import topics
from groundstation.bus.curve import (
    CurveCredentials,
    secure_client,
    secure_server,
    start_authenticator,
)
from groundstation.bus.subscriber import Subscriber
from groundstation.config import BusSettings
from groundstation.messages import Message

log = logging.getLogger(__name__)

HIGH_WATER_MARK = 100_000
"""Send and receive queue bound, messages (libzmq zmq_setsockopt(3) ZMQ_SNDHWM: a PUB socket
drops what exceeds its high-water mark, so a low one loses messages in bursts)."""
LINGER_MS = 200
RECONNECT_IVL_MS = 10
"""How soon a client socket tries its endpoint again after losing it (libzmq
zmq_setsockopt(3) ZMQ_RECONNECT_IVL, 100 ms by default): a bus taken over by its standby
is reached by every publisher and subscriber within this."""


@dataclass(frozen=True)
class BusAddress:
    """Where publishers connect (``publish``) and where subscribers connect (``subscribe``)."""

    publish: str
    subscribe: str


def address(settings: BusSettings, ipc_dir: Path | None = None) -> BusAddress:
    """The forwarder's endpoints for the config's ``[bus]`` table.

    ipc needs a socket directory: ``settings.ipc_dir`` or else ``ipc_dir`` (the launcher makes
    a fresh one per run). tcp binds exactly ``settings.host`` (loopback by default).
    """
    if settings.transport == "tcp":
        host = f"[{settings.host}]" if ":" in settings.host else settings.host
        return BusAddress(
            f"tcp://{host}:{settings.base_port}", f"tcp://{host}:{settings.base_port + 1}"
        )
    directory = settings.ipc_dir or ipc_dir
    if directory is None:
        raise ValueError("an ipc bus needs a socket directory (bus.ipc_dir or --ipc-dir)")
    return BusAddress(f"ipc://{directory}/pub", f"ipc://{directory}/sub")


def private_endpoint(settings: BusSettings, ipc_dir: Path | None, name: str) -> str:
    """The endpoint of a point-to-point socket beside the bus (not through the forwarder),
    between two processes of one computer (a controller process and its link process, a link
    process and the mock plant): always ``ipc://<socket dir>/<name>``, whatever the bus's
    transport, so no key is needed (the directory is the launcher's, mode 0700). The side
    that must outlive the other binds it."""
    directory = settings.ipc_dir or ipc_dir
    if directory is None:
        raise ValueError("a private socket needs a socket directory (bus.ipc_dir or --ipc-dir)")
    return f"ipc://{directory}/{name}"


class Publisher:
    """Publishes messages on their topics; assigns per-publisher sequence numbers within a
    random incarnation id (16 hex digits, drawn here: a restarted process is a new one)."""

    def __init__(self, socket: zmq.Socket) -> None:
        self.socket = socket
        self._seq = itertools.count()
        self.incarnation = os.urandom(topics.INCARNATION_BYTES // 2).hex().encode("ascii")
        self.frames = 0  # frames published: the wire counter within the incarnation
        self.sent = 0

    def seq(self) -> int:
        """The next sequence number of this publisher."""
        return next(self._seq)

    def publish(self, msg: Message) -> None:
        data = topics.frame(topics.topic_of(msg), codec.encode(msg), self.incarnation, self.frames)
        self.frames += 1
        self.send_raw(data)

    def send_raw(self, data: bytes) -> None:
        """Send one frame as is (tests use it to put malformed frames on the bus)."""
        try:
            self.socket.send(data, zmq.NOBLOCK)
            self.sent += 1
        except zmq.Again:
            log.warning("bus: send queue full, message dropped")


class Bus:
    """One process's access to the bus: a context, the endpoints and the CURVE keys."""

    def __init__(
        self,
        where: BusAddress,
        curve: CurveCredentials | None = None,
        context: zmq.Context | None = None,
    ) -> None:
        self.where = where
        self.curve = curve
        self.context = context or zmq.Context()
        self._own_context = context is None
        self.subscribers: list[Subscriber] = []
        self._sockets: list[zmq.Socket] = []

    def _socket(self, kind: int) -> zmq.Socket:
        sock = self.context.socket(kind)
        sock.linger = LINGER_MS
        sock.reconnect_ivl = RECONNECT_IVL_MS
        if self.curve is not None:
            secure_client(sock, self.curve)
        self._sockets.append(sock)
        return sock

    def publisher(self) -> Publisher:
        sock = self._socket(zmq.PUB)
        sock.sndhwm = HIGH_WATER_MARK
        sock.connect(self.where.publish)
        return Publisher(sock)

    def subscriber(
        self, *prefixes: bytes, latest: bool = False, expect: type[Message] = Message
    ) -> Subscriber:
        """A subscriber of ``prefixes`` (from :mod:`groundstation.bus.topics`); with ``latest``
        its ``recv`` gives the newest valid message of its one topic."""
        if not prefixes:
            raise ValueError("subscribe to at least one topic prefix")
        if latest and len(prefixes) != 1:
            raise ValueError("a latest-value subscriber keeps one message: give it one topic")
        sock = self._socket(zmq.SUB)
        sock.rcvhwm = HIGH_WATER_MARK
        for prefix in prefixes:
            sock.setsockopt(zmq.SUBSCRIBE, prefix)
        sock.connect(self.where.subscribe)
        sub = Subscriber(sock, prefixes, expect, latest)
        self.subscribers.append(sub)
        return sub

    def dropped(self) -> int:
        """Frames dropped by all subscribers of this process."""
        return sum(s.counts.dropped for s in self.subscribers)

    def close(self) -> None:
        for sock in self._sockets:
            sock.close()
        self._sockets.clear()
        if self._own_context and not self.context.closed:
            self.context.term()


def report_drops(bus: Bus, reported: int, event: Callable[[str, str, str], None]) -> int:
    """Tell ``event`` (kind, vehicle, detail) of the frames ``bus``'s subscribers dropped
    since ``reported`` were: a ``bus_dropped`` event; returns the count now reported."""
    dropped = bus.dropped()
    if dropped > reported:
        reasons = "; ".join(sorted({s.counts.last_reason for s in bus.subscribers
                                    if s.counts.dropped}))  # fmt: skip
        event("bus_dropped", "", f"{dropped} frames dropped; last: {reasons}")
    return dropped


class Forwarder:
    """The XSUB/XPUB forwarder, run in a thread on its own context (``start``/``stop``).

    With ``curve`` both sockets are CURVE servers and a ZAP authenticator on the same context
    admits only the config's client key.
    """

    def __init__(self, where: BusAddress, curve: CurveCredentials | None = None) -> None:
        self.where = where
        self.curve = curve
        self.context = zmq.Context()
        self.authenticator = start_authenticator(self.context, curve) if curve else None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    def start(self, timeout_s: float = 5.0) -> None:
        """Bind both sockets and forward in a thread; raises if binding failed."""
        self._thread = threading.Thread(target=self._run, name="bus-forwarder", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise TimeoutError("bus forwarder did not start")
        if self._error is not None:
            raise self._error

    def _run(self) -> None:
        sockets = []
        try:
            front, back = self.context.socket(zmq.XSUB), self.context.socket(zmq.XPUB)
            sockets += [front, back]
            for sock in sockets:
                sock.linger = 0
                sock.sndhwm = sock.rcvhwm = HIGH_WATER_MARK
                if self.curve is not None:
                    secure_server(sock, self.curve)
            front.bind(self.where.publish)
            back.bind(self.where.subscribe)
        except BaseException as exc:  # reported to start(), which raises it
            self._error = exc
            self._ready.set()
            for sock in sockets:
                sock.close(linger=0)
            return
        self._ready.set()
        try:
            zmq.proxy(front, back)
        except zmq.ContextTerminated:
            pass
        finally:
            for sock in sockets:
                sock.close(linger=0)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self) -> None:
        """End forwarding: terminating the context ends the proxy, which closes its sockets."""
        if self.authenticator is not None:
            self.authenticator.stop()
        self.context.term()
        if self._thread is not None:
            self._thread.join(2.0)
