"""Does a vehicle answer at its URI, and which firmware does it run? A pre-flight probe made
on the bare dongle (a Crazyradio or the fake one), before cflib or any process opens it.

On the dongle's channel, data rate and address of the URI (cflib's ``RadioDriver.parse_uri``)
it sends null packets (header 0xFF, as cflib's radio thread polls) until one is
acknowledged; none in ``NULL_ATTEMPTS`` transactions (each with the dongle's automatic
retries) means nobody listens there: the vehicle is off, out of range, or the URI is wrong.
A vehicle that answers is asked, as cflib's connection does, for safelink (``FF 05 01``
echoed) and then for its firmware release and device type (platformservice.c
``versionCommand``: port 13, channel 1, commands 1 and 2), the answers collected from the
acknowledgements' payloads (with safelink's one-bit sequence numbers as cflib's
radiodriver ``_send_packet_safe`` keeps them). Nothing here arms, writes a parameter or
commands thrust.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from cflib.crtp.radiodriver import RadioDriver

NULL = (0xFF,)
SAFELINK_ENABLE = (0xFF, 0x05, 0x01)
NULL_ATTEMPTS = 10
SAFELINK_ATTEMPTS = 10
ARC = 3  # the dongle's automatic retries, as cflib sets them
PORT_PLATFORM, VERSION_CHANNEL = 13, 1
GET_FIRMWARE_VERSION, GET_DEVICE_TYPE_NAME = 1, 2


@dataclass(frozen=True)
class Answer:
    """What a probe found at one URI: whether anything acknowledged, and what the firmware
    said it is ("" for what it did not answer within the probe's time)."""

    acked: bool
    release: str = ""
    device_type: str = ""


class _Link:
    """A packet exchange on the dongle's current channel and address (safelink if enabled)."""

    def __init__(self, radio) -> None:
        self.radio = radio
        self.safe = False
        self.up, self.down = 0, 0

    def send(self, data) -> tuple[bool, bytes]:
        packet = bytearray(data)
        if self.safe:
            packet[0] = (packet[0] & 0xF3) | self.up << 3 | self.down << 2
        ack = self.radio.send_packet(packet)
        if not (ack and ack.ack):
            return False, b""
        payload = bytes(ack.data or b"")
        if self.safe:
            self.up = 1 - self.up
            if not payload or (payload[0] & 0x04) != self.down << 2:
                return True, b""  # a repeat of a payload already taken
            self.down = 1 - self.down
        return True, payload

    def enable_safelink(self) -> None:
        for _ in range(SAFELINK_ATTEMPTS):
            ack = self.radio.send_packet(SAFELINK_ENABLE)
            if ack and ack.ack and tuple(ack.data or ()) == SAFELINK_ENABLE:
                self.safe, self.up, self.down = True, 0, 0
                return


def _is_version_answer(payload: bytes) -> bool:
    return (
        len(payload) >= 2
        and payload[0] >> 4 == PORT_PLATFORM
        and payload[0] & 0x03 == VERSION_CHANNEL
        and payload[1] in (GET_FIRMWARE_VERSION, GET_DEVICE_TYPE_NAME)
    )


def probe_vehicle(radio, uri: str, answer_timeout_s: float = 0.5) -> Answer:
    """Probe the vehicle at ``uri`` on ``radio`` (an opened Crazyradio or fake one): see the
    module docstring. Waits at most ``answer_timeout_s`` for the firmware's version answers."""
    _, channel, datarate, address, _ = RadioDriver.parse_uri(uri)
    radio.set_channel(channel)
    radio.set_data_rate(datarate)
    radio.set_address(address)
    radio.set_arc(ARC)
    link = _Link(radio)
    if not any(link.send(NULL)[0] for _ in range(NULL_ATTEMPTS)):
        return Answer(False)
    link.enable_safelink()
    header = PORT_PLATFORM << 4 | 0x0C | VERSION_CHANNEL
    pending = [GET_FIRMWARE_VERSION, GET_DEVICE_TYPE_NAME]
    texts: dict[int, str] = {}
    deadline = time.monotonic() + answer_timeout_s
    while len(texts) < 2 and time.monotonic() < deadline:
        data = (header, pending[0]) if pending else NULL
        acked, payload = link.send(data)
        if acked and pending and data is not NULL:
            pending.pop(0)
        if _is_version_answer(payload):
            texts[payload[1]] = payload[2:].split(b"\0")[0].decode(errors="replace")
    return Answer(True, texts.get(GET_FIRMWARE_VERSION, ""), texts.get(GET_DEVICE_TYPE_NAME, ""))
