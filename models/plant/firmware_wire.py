"""What the simulated firmware reads from the CRTP packets it receives (its own decoder).

Written from the firmware's packet structures (bitcraze/crazyflie-firmware), not from the
ground's encoder:

- port 3 (COMMANDER) channel 0: ``struct CommanderCrtpLegacyValues {float roll; float pitch;
  float yaw; uint16_t thrust;}`` packed, little endian (crtp_commander_rpyt.c);
- port 2 (PARAM) channel 2: a write, ``uint16_t id`` then the value in the parameter's type
  (param.c, protocol version >= 4);
- port 6 (LOCALIZATION): channel 0 ``struct CrtpExtPosition {float x, y, z}``; channel 1
  (generic) a type byte: 3 EMERGENCY_STOP, 4 EMERGENCY_STOP_WATCHDOG, 8 EXT_POSE followed by
  ``float x, y, z, qx, qy, qz, qw`` (crtp_localization_service.c);
- port 7 (COMMANDER_GENERIC): channel 0 type 0 is the stop setpoint; channel 1 (meta) type 0
  ``notify setpoint stop`` with ``uint32_t remainValidMillisecs`` (crtp_commander_generic.c);
- port 8 (SETPOINT_HL): command 8 ``land`` (struct data_land_2: ``uint8_t groupMask; float
  height; float yaw; bool useCurrentYaw; float duration``) and command 3 ``stop`` (struct
  data_stop: ``uint8_t groupMask``), crtp_commander_high_level.c; its other commands are
  read as not modelled;
- port 9 (SUPERVISOR) channel 1: command 0x03 emergency stop, 0x04 emergency-stop watchdog
  (crtp_supervisor.c, protocol 12).

A CRTP header byte is ``port << 4 | link bits << 2 | channel`` (crtp.h).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from models.plant.firmware_toc import PARAMS

PORT_PARAM, PORT_COMMANDER, PORT_LOCALIZATION = 2, 3, 6
PORT_COMMANDER_GENERIC, PORT_SETPOINT_HL, PORT_SUPERVISOR = 7, 8, 9


@dataclass(frozen=True)
class CrtpPacket:
    """One CRTP packet as the firmware gets it: port, channel, payload bytes."""

    port: int
    channel: int
    data: bytes

    @classmethod
    def from_wire(cls, raw: bytes) -> CrtpPacket:
        """A packet from its header byte and payload."""
        if not raw:
            raise ValueError("an empty CRTP packet")
        return cls(raw[0] >> 4, raw[0] & 0x03, bytes(raw[1:]))


@dataclass(frozen=True)
class Rpyt:
    """A legacy commander packet as read: roll, pitch [deg or deg/s], yaw [deg/s], thrust."""

    roll: float
    pitch: float
    yaw: float
    thrust: int


@dataclass(frozen=True)
class ParamWrite:
    """A parameter write: full name and value (None: an unknown id)."""

    name: str
    value: float | None


@dataclass(frozen=True)
class EmergencyStop:
    """An emergency stop request (supervisor: locked, reboot required)."""

    source: str


@dataclass(frozen=True)
class EmergencyStopWatchdog:
    """An emergency-stop watchdog notification."""

    source: str


@dataclass(frozen=True)
class ExtPose:
    """An external pose: position [m] and quaternion [qx, qy, qz, qw] (None for extpos)."""

    position_m: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float] | None


@dataclass(frozen=True)
class NotifySetpointStop:
    """Lower the priority of the low-level setpoint so the high-level commander takes over."""

    remain_valid_ms: int


@dataclass(frozen=True)
class StopSetpoint:
    """The generic commander's stop setpoint (motors off)."""


@dataclass(frozen=True)
class HighLevelLand:
    """A high-level land: to height [m, absolute] over ``duration_s``, turning to ``yaw_rad``
    unless ``use_current_yaw``; for the vehicles of ``group_mask`` (0: all)."""

    height_m: float
    duration_s: float
    yaw_rad: float
    use_current_yaw: bool
    group_mask: int


@dataclass(frozen=True)
class HighLevelStop:
    """A high-level stop: the planner stops (motors off), for ``group_mask`` (0: all)."""

    group_mask: int


@dataclass(frozen=True)
class HighLevelOther:
    """A high-level command this firmware model does not fly (take-off, go-to, ...)."""

    command: int


@dataclass(frozen=True)
class Undecoded:
    """A packet this firmware model does not act on, or cannot read (``reason``)."""

    port: int
    channel: int
    reason: str


Decoded = (
    Rpyt | ParamWrite | EmergencyStop | EmergencyStopWatchdog | ExtPose | NotifySetpointStop
    | StopSetpoint | HighLevelLand | HighLevelStop | HighLevelOther | Undecoded
)  # fmt: skip

_RPYT = struct.Struct("<fffH")
_POS = struct.Struct("<fff")
_POSE = struct.Struct("<fffffff")
_LAND = struct.Struct("<BffBf")
_HL_LAND, _HL_STOP = 8, 3


def decode_rpyt(payload: bytes) -> Rpyt:
    """The commander's reading of a port 3 channel 0 payload (ValueError: wrong length)."""
    if len(payload) != _RPYT.size:
        raise ValueError(f"a legacy setpoint has {_RPYT.size} bytes, got {len(payload)}")
    roll, pitch, yaw, thrust = _RPYT.unpack(payload)
    return Rpyt(roll, pitch, yaw, thrust)


def decode(packet: CrtpPacket) -> Decoded:
    """What the firmware does with ``packet``."""
    port, ch, data = packet.port, packet.channel, packet.data
    try:
        if port == PORT_COMMANDER and ch == 0:
            return decode_rpyt(data)
        if port == PORT_PARAM and ch == 2:
            return _param_write(data)
        if port == PORT_LOCALIZATION and ch == 0:
            return ExtPose(_POS.unpack(data[: _POS.size]), None)
        if port == PORT_LOCALIZATION and ch == 1:
            return _localization(data)
        if port == PORT_COMMANDER_GENERIC:
            return _generic(ch, data)
        if port == PORT_SETPOINT_HL:
            return _high_level(data)
        if port == PORT_SUPERVISOR and ch == 1 and data[:1] in (b"\x03", b"\x04"):
            kind = EmergencyStop if data[0] == 3 else EmergencyStopWatchdog
            return kind("supervisor")
    except (struct.error, IndexError, ValueError) as exc:
        return Undecoded(port, ch, f"malformed: {exc}")
    return Undecoded(port, ch, "not modelled")


def _param_write(data: bytes) -> ParamWrite:
    (ident,) = struct.unpack("<H", data[:2])
    if ident >= len(PARAMS):
        return ParamWrite(f"<id {ident}>", None)
    var = PARAMS[ident]
    (value,) = struct.unpack(var.struct, data[2 : 2 + struct.calcsize(var.struct)])
    return ParamWrite(var.full_name, float(value))


def _localization(data: bytes) -> Decoded:
    kind = data[0]
    if kind == 3:
        return EmergencyStop("localization")
    if kind == 4:
        return EmergencyStopWatchdog("localization")
    if kind == 8:
        v = _POSE.unpack(data[1 : 1 + _POSE.size])
        return ExtPose(tuple(v[:3]), tuple(v[3:]))
    return Undecoded(PORT_LOCALIZATION, 1, f"generic type {kind} not modelled")


def _high_level(data: bytes) -> Decoded:
    command = data[0]
    if command == _HL_LAND:
        mask, height, yaw, current, duration = _LAND.unpack(data[1 : 1 + _LAND.size])
        return HighLevelLand(height, duration, yaw, bool(current), mask)
    if command == _HL_STOP:
        return HighLevelStop(data[1])
    return HighLevelOther(command)


def _generic(ch: int, data: bytes) -> Decoded:
    if ch == 0 and data[:1] == b"\x00":
        return StopSetpoint()
    if ch == 1 and data[:1] == b"\x00":
        (ms,) = struct.unpack("<I", data[1:5])
        return NotifySetpointStop(ms)
    return Undecoded(PORT_COMMANDER_GENERIC, ch, "not modelled")
