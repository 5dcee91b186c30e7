"""Topics of the bus, built in this one place.

A topic is ``<stream>`` or ``<stream>/<key>`` (key: a vehicle, or ``<process>/<vehicle>`` for
timing), ASCII, followed by one space: the frame on the wire is
``topic + b" " + incarnation + counter + b" " + payload`` (one ZeroMQ frame; the incarnation
names the publisher's lifetime, its counter orders the frames of one topic within it). Names never
contain ``/`` or a space, so subscribing to ``exact(...)`` (topic with its space) matches that
topic only, and ``stream_prefix(...)`` matches every key of a stream.

Streams and their keys:

========== ========================= ==========================================
stream     key                       message
========== ========================= ==========================================
state      vehicle                   VehicleState (mocap process)
command    vehicle                   Command (controller process)
reference  vehicle                   Reference (controller process)
diag       vehicle                   ControlDiagnostics (controller process)
timing     process/vehicle           TimingStats (controllers, radios)
link       vehicle                   LinkStats (radio process)
setpoint   vehicle                   LinkSetpoint (mock radio link -> mock plant)
frame      (none)                    MocapFrame (mock plant -> mock mocap source)
mocap_health (none)                  MocapHealth (mocap process -> supervisor)
verdict    (none)                    Verdict (supervisor)
phase      (none)                    FlightPhase (launcher)
heartbeat  process                   Heartbeat (every process)
event      process                   FlightEvent (every process)
========== ========================= ==========================================
"""

from __future__ import annotations

from groundstation import messages as m

SEPARATOR = b" "

_STREAM_OF: dict[type[m.Message], str] = {
    m.VehicleState: "state",
    m.Command: "command",
    m.Reference: "reference",
    m.ControlDiagnostics: "diag",
    m.TimingStats: "timing",
    m.LinkStats: "link",
    m.LinkSetpoint: "setpoint",
    m.MocapFrame: "frame",
    m.MocapHealth: "mocap_health",
    m.Verdict: "verdict",
    m.FlightPhase: "phase",
    m.Heartbeat: "heartbeat",
    m.FlightEvent: "event",
}
STREAMS: frozenset[str] = frozenset(_STREAM_OF.values())


class TopicError(ValueError):
    """A topic part that is empty or contains a separator."""


def topic(stream: str, *keys: str) -> bytes:
    """The topic of ``stream`` for ``keys`` (no separator): e.g. ``topic("state", "cf1")``."""
    if stream not in STREAMS:
        raise TopicError(f"unknown stream {stream!r}")
    for key in keys:
        if not key or "/" in key or " " in key:
            raise TopicError(f"topic key {key!r} must be non-empty without '/' or spaces")
    return "/".join((stream, *keys)).encode("ascii")


def exact(stream: str, *keys: str) -> bytes:
    """Subscription prefix that matches this one topic only."""
    return topic(stream, *keys) + SEPARATOR


def stream_prefix(stream: str) -> bytes:
    """Subscription prefix that matches every topic of ``stream``."""
    if stream not in STREAMS:
        raise TopicError(f"unknown stream {stream!r}")
    return stream.encode("ascii")


def topic_of(msg: m.Message) -> bytes:
    """The topic a message is published on (its stream, and its vehicle or process)."""
    stream = _STREAM_OF.get(type(msg))
    if stream is None:
        raise TopicError(f"no stream for {type(msg).__name__}")
    if isinstance(msg, m.TimingStats):
        keys = (msg.process, msg.vehicle) if msg.vehicle else (msg.process,)
        return topic(stream, *keys)
    if isinstance(msg, m.Heartbeat):
        return topic(stream, msg.process)
    if isinstance(msg, m.FlightEvent):
        return topic(stream, msg.source)
    vehicle = getattr(msg, "vehicle", None)
    return topic(stream, vehicle) if vehicle else topic(stream)


INCARNATION_BYTES = 16
"""A publisher's incarnation on the wire: 16 lower-case hex digits (a random 64-bit id drawn
when the publisher is made), followed by its frame counter (16 hex digits, from 0): a
restarted process is a new incarnation, so its counter starting again is no replay."""
RAW_INCARNATION = b"0" * INCARNATION_BYTES
"""The incarnation of frames built without a publisher (tests putting frames on the bus)."""
_HEX = frozenset(b"0123456789abcdef")
_HEADER = 2 * INCARNATION_BYTES


def frame(
    topic_bytes: bytes, payload: bytes, incarnation: bytes = RAW_INCARNATION, counter: int = 0
) -> bytes:
    """``topic SP incarnation counter SP payload``: one ZeroMQ frame (subscriptions match the
    topic); ``counter`` is the publisher's count of frames sent before this one."""
    return b"%s %s%016x %s" % (topic_bytes, incarnation, counter, payload)


def split(data: bytes) -> tuple[bytes, bytes, int, bytes] | None:
    """(topic, incarnation, counter, payload) of a frame, or None when it is not one."""
    head, sep, rest = data.partition(SEPARATOR)
    if not sep or len(rest) <= _HEADER or rest[_HEADER : _HEADER + 1] != SEPARATOR:
        return None
    header = rest[:_HEADER]
    if not _HEX.issuperset(header):
        return None
    n = INCARNATION_BYTES
    return head, header[:n], int(header[n:], 16), rest[_HEADER + 1 :]
