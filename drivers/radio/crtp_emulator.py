"""The firmware side of one Crazyflie's radio link, behind the fake dongle.

Two layers, each with its own decoding of the bytes it receives:

- the radio (the Crazyflie's nRF51, crazyflie2-nrf-firmware): every transaction's
  acknowledgement carries the next packet of the firmware's transmit queue, or a null packet
  (header 0xF3) when there is none; "safelink" (enabled by the 3-byte packet FF 05 01, which
  is echoed) numbers packets with one bit each way (header bits 3 and 2, as cflib's
  radiodriver ``_send_packet_safe`` expects): an uplink packet whose bit did not change is a
  resend and is not delivered again, and the downlink packet is repeated until the ground's
  bit says it arrived;
- the CRTP services of the STM32 firmware that a cflib connection uses (bitcraze/
  crazyflie-firmware): link echo and source (crtpservice.c), platform version commands
  (platformservice.c), parameter and log TOCs, parameter reads and writes (param.c), log blocks
  (log.c, drivers.radio.emulated_log), the memory count (none), supervisor info and arming
  answers (crtp_supervisor.c).

Everything that acts on the vehicle (legacy setpoints on port 3, parameter writes, emergency
stop and its watchdog, external poses, the generic and high-level commanders) goes to the
plant as the raw packet (``to_plant(t_s, header, payload)``), where the simulated firmware
decodes it itself (models.plant.firmware_wire). Log variables read the plant's newest
telemetry (``telemetry() -> {log name: value}``).
"""

from __future__ import annotations

import collections
import struct
import time
from collections.abc import Callable, Iterable, Mapping

from drivers.radio.emulated_log import LogBlocks
from drivers.radio.emulated_toc import TocServer
from models.plant.firmware_toc import (
    LOG_TYPES,
    LOGS,
    PARAM_READ_ONLY,
    PARAM_TYPES,
    PARAMS,
    boot_params,
)
from models.plant.settings import FirmwareSettings

SAFELINK_ENABLE = b"\xff\x05\x01"
NULL_HEADER = 0xF3
TX_QUEUE = 16  # packets the firmware's CRTP transmit queue holds; more are dropped
PORT_PARAM, PORT_COMMANDER, PORT_MEM, PORT_LOG, PORT_LOCALIZATION = 2, 3, 4, 5, 6
PORT_GENERIC, PORT_HL, PORT_SUPERVISOR, PORT_PLATFORM, PORT_LINK = 7, 8, 9, 13, 15
TO_PLANT = frozenset({PORT_COMMANDER, PORT_LOCALIZATION, PORT_GENERIC, PORT_HL})
SOURCE_TEXT = b"Bitcraze Crazyflie"
LOG_MAX_BLOCKS, LOG_MAX_OPS = 16, 128


def header(port: int, channel: int) -> int:
    """A CRTP header byte (crtp.h), with the two link bits set as the firmware sends them."""
    return (port & 0x0F) << 4 | 0x0C | (channel & 0x03)


class CrtpEmulator:
    """One emulated vehicle: ``receive(radio packet) -> acknowledgement payload``.

    ``ignore_writes`` names parameters whose writes it acknowledges without taking them (a
    fault, for tests: the read-back then differs). ``observers`` are called with (t_s, port,
    channel, payload) for every packet delivered to the firmware.
    """

    def __init__(
        self,
        vehicle: str,
        firmware: FirmwareSettings,
        to_plant: Callable[[float, int, bytes], None] | None = None,
        telemetry: Callable[[], Mapping[str, float] | None] | None = None,
        clock: Callable[[], float] = time.monotonic,
        ignore_writes: Iterable[str] = (),
    ) -> None:
        self.vehicle = vehicle
        self.firmware = firmware
        self.to_plant = to_plant
        self.telemetry = telemetry
        self.clock = clock
        self.ignore_writes = frozenset(ignore_writes)
        self.observers: list[Callable[[float, int, int, bytes], None]] = []
        self.params = boot_params()
        self.params["firmware.modified"] = 0.0
        self.param_toc = TocServer(
            [
                (PARAM_TYPES[v.ctype] | (PARAM_READ_ONLY if v.read_only else 0), v.group, v.name)
                for v in PARAMS
            ]
        )
        self.log_toc = TocServer(
            [(LOG_TYPES[v.ctype], v.group, v.name) for v in LOGS],
            bytes([LOG_MAX_BLOCKS, LOG_MAX_OPS]),
        )
        self.logs = LogBlocks(LOGS)
        self.boot_s = clock()
        self.tx: collections.deque[bytes] = collections.deque()
        self.dropped_tx = 0
        self.delivered = 0
        self.estop = False
        self._safelink = False
        self._last_up = 1
        self._held: bytes | None = None
        self._held_bit = 0

    # --- the radio (nRF51) ---------------------------------------------------------------

    def receive(self, raw: bytes) -> bytes:
        """One received radio packet -> the payload of its acknowledgement."""
        if raw == SAFELINK_ENABLE:
            self._safelink, self._last_up, self._held = True, 1, None
            return SAFELINK_ENABLE
        now = self.clock()
        self._queue_logs(now)
        if not raw:
            return self._downlink(None)
        head = raw[0]
        null = head & 0xF3 == NULL_HEADER
        # the acknowledgement leaves with the packet: its payload was queued before (an
        # answer to this packet goes in a later acknowledgement, as on the radio)
        if self._safelink:
            up, down = (head >> 3) & 1, (head >> 2) & 1
            fresh = up != self._last_up
            self._last_up = up
            ack = self._downlink(down)
            if fresh and not null:
                self._deliver(head >> 4, head & 0x03, bytes(raw[1:]), now)
            return ack
        ack = self._downlink(None)
        if not null:
            self._deliver(head >> 4, head & 0x03, bytes(raw[1:]), now)
        return ack

    def _downlink(self, down: int | None) -> bytes:
        if down is None:
            return self.tx.popleft() if self.tx else bytes([NULL_HEADER])
        if self._held is None or down != self._held_bit:
            self._held = self.tx.popleft() if self.tx else bytes([NULL_HEADER])
            self._held_bit = down
        packet = self._held
        return bytes([(packet[0] & 0xF3) | 0x08 | (down << 2)]) + packet[1:]

    def send(self, port: int, channel: int, payload: bytes) -> None:
        """Queue a packet to the ground (dropped when the transmit queue is full)."""
        if len(self.tx) >= TX_QUEUE:
            self.dropped_tx += 1
            return
        self.tx.append(bytes([header(port, channel)]) + payload)

    def _queue_logs(self, now: float) -> None:
        # the values (the plant's newest telemetry) are read only when a block is due, not
        # at each of the 900 transactions a second (14 -> 5 us per transaction, here)
        if now < self.logs.next_due_s():
            return
        values = self.log_values()
        for payload in self.logs.due(now, values, self.boot_s):
            self.send(PORT_LOG, 2, payload)

    def log_values(self) -> dict[str, float]:
        """What the log variables read now: the plant's telemetry over quiet defaults."""
        values = {"pm.vbat": self.firmware.battery_v, "acc.z": 1.0, "stateEstimate.qw": 1.0}
        values["supervisor.info"] = 0x004C if self.estop else 0x000D
        got = self.telemetry() if self.telemetry is not None else None
        if got:
            values.update(got)
        return values

    # --- the firmware's CRTP services (STM32) --------------------------------------------

    def _deliver(self, port: int, channel: int, data: bytes, now: float) -> None:
        self.delivered += 1
        for observe in self.observers:
            observe(now, port, channel, data)
        if port in TO_PLANT:
            if port == PORT_LOCALIZATION and channel == 1 and data[:1] == b"\x03":
                self.estop = True
            self._forward(now, port, channel, data)
        elif port == PORT_LINK:
            self._link(channel, data)
        elif port == PORT_PLATFORM:
            self._platform(channel, data)
        elif port == PORT_PARAM:
            self._param(channel, data, now)
        elif port == PORT_LOG:
            self._log(channel, data, now)
        elif port == PORT_MEM and channel == 0 and data[:1] == b"\x01":
            self.send(PORT_MEM, 0, b"\x01\x00")  # CMD_INFO_NBR: no memories
        elif port == PORT_SUPERVISOR:
            self._supervisor(channel, data, now)

    def _forward(self, now: float, port: int, channel: int, data: bytes) -> None:
        if self.to_plant is not None:
            self.to_plant(now, header(port, channel), data)

    def _link(self, channel: int, data: bytes) -> None:
        if channel == 0:
            self.send(PORT_LINK, 0, data)  # echo (cflib's latency ping)
        elif channel == 1:
            self.send(PORT_LINK, 1, SOURCE_TEXT.ljust(30, b"\0"))

    def _platform(self, channel: int, data: bytes) -> None:
        if channel == 0:
            self.send(PORT_PLATFORM, 0, data)
        elif channel == 1 and data:
            texts = {1: self.firmware.release, 2: self.firmware.device_type}
            if data[0] == 0:
                version = struct.pack("<i", self.firmware.crtp_protocol_version)
                self.send(PORT_PLATFORM, 1, b"\x00" + version)
            elif data[0] in texts:
                self.send(PORT_PLATFORM, 1, bytes([data[0]]) + texts[data[0]].encode()[:29])

    def _param(self, channel: int, data: bytes, now: float) -> None:
        if channel == 0:
            reply = self.param_toc.answer(data)
            if reply is not None:
                self.send(PORT_PARAM, 0, reply)
            return
        if channel not in (1, 2) or len(data) < 2:
            return
        (ident,) = struct.unpack("<H", data[:2])
        if ident >= len(PARAMS):
            return
        var = PARAMS[ident]
        if channel == 1:
            value = struct.pack(var.struct, _typed(var.ctype, self.params[var.full_name]))
            self.send(PORT_PARAM, 1, data[:2] + b"\x00" + value)
            return
        size = struct.calcsize(var.struct)
        if len(data) < 2 + size:
            return
        (value,) = struct.unpack(var.struct, data[2 : 2 + size])
        if not var.read_only and var.full_name not in self.ignore_writes:
            self.params[var.full_name] = float(value)
            self._forward(now, PORT_PARAM, 2, data)
        stored = struct.pack(var.struct, _typed(var.ctype, self.params[var.full_name]))
        self.send(PORT_PARAM, 2, data[:2] + stored)

    def _log(self, channel: int, data: bytes, now: float) -> None:
        if channel == 0:
            reply = self.log_toc.answer(data)
            if reply is not None:
                self.send(PORT_LOG, 0, reply)
        elif channel == 1 and data:
            self.send(PORT_LOG, 1, self.logs.settings(data, now))

    def _supervisor(self, channel: int, data: bytes, now: float) -> None:
        if not data:
            return
        cmd = data[0]
        if channel == 0 and cmd == 0x0C:  # CMD_GET_STATE_BITFIELD
            bits = int(self.log_values().get("supervisor.info", 0))
            self.send(PORT_SUPERVISOR, 0, bytes([0x80 | cmd]) + struct.pack("<H", bits))
        elif channel == 1 and cmd in (0x01, 0x02):  # arm, recover: accepted
            self.send(PORT_SUPERVISOR, 1, bytes([0x80 | cmd, 1, 1]))
        elif channel == 1 and cmd in (0x03, 0x04):  # emergency stop, its watchdog
            self.estop = self.estop or cmd == 0x03
            self._forward(now, PORT_SUPERVISOR, 1, data)


def _typed(ctype: str, value: float):
    return float(value) if ctype == "float" else int(value)
