"""The numpy side of the simulated firmware: what each received CRTP packet changes.

Packets are decoded with the firmware's own decoder (models.plant.firmware_wire) and act on
one vehicle's rows of the plant arrays (layout Z and U) between physics steps:

- a legacy setpoint becomes the pending setpoint (models.plant.firmware.receive_rpyt); a raw
  thrust of 0 releases the thrust lock; while locked by an emergency stop, setpoints are
  ignored (supervisor.c: Locked, reboot required);
- a write of ``flightmode.stabModeRoll`` / ``stabModePitch`` switches that axis between rate
  (0) and angle (1) mode (crtp_commander_rpyt.c); one of ``stabilizer.estimator`` selects
  whether external poses reach the onboard estimate (2, Kalman); a non-zero
  ``stabilizer.stop`` is an emergency stop (supervisor.c);
- an emergency stop (supervisor port or localization port) locks the vehicle; a watchdog
  notification restarts the emergency-stop watchdog (and arms it, the first time);
- the generic commander's stop setpoint stops the motors;
- external poses feed the onboard estimate, and the high-level commander's packets (the
  setpoint-stop notification, land, stop) act on it (models.plant.firmware_hl, which the
  plant runs at 100 Hz between physics steps); a legacy or generic setpoint takes the vehicle
  back (CRTP priority). Its other commands are reported as not modelled.

A packet is a :class:`~models.plant.firmware_wire.CrtpPacket`, or the payload of a legacy
setpoint (``bytes``, or any object ``bytes()`` turns into one).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from typing import Any

import numpy as np

from models.plant import firmware_wire as wire
from models.plant.events import PlantEvent
from models.plant.firmware import receive_rpyt
from models.plant.firmware_hl import HighLevelCommander, yaw_of
from models.plant.firmware_toc import ANGLE, KALMAN, PARAM_ID
from models.plant.layout import U, Z
from models.plant.settings import FirmwareSettings
from models.state import QUAT

Packet = Any
"""A CrtpPacket, a legacy-setpoint payload (bytes), or an object bytes() converts to one."""

_U_PACKET = slice(U["fresh"].start, U["ratio"].stop)  # fresh, rates (3), ratio in this order
_U_WARNED = U.index("lock_warned")
_Z_LOCKED, _Z_ESTOP, _Z_ES_WD = Z.index("locked"), Z.index("estop"), Z.index("es_wd")
_Z_ANGLE = Z["angle_mode"]
_X = Z["x"]
_STAB_AXES = {"flightmode.stabModeRoll": 0, "flightmode.stabModePitch": 1}


def boot_firmware_row(z_row: np.ndarray, params: Mapping[str, float]) -> None:
    """Set a vehicle's firmware fields for a boot with these parameter values."""
    for name, axis in _STAB_AXES.items():
        z_row[_Z_ANGLE.start + axis] = 1.0 if int(params[name]) == ANGLE else 0.0
    z_row[_Z_ESTOP] = 1.0 if params.get("stabilizer.stop", 0.0) else 0.0
    z_row[_Z_ES_WD] = -1.0


def decode_packet(packet: Packet) -> wire.Decoded:
    """The firmware's reading of one packet."""
    if isinstance(packet, wire.CrtpPacket):
        return wire.decode(packet)
    try:
        payload = packet if isinstance(packet, bytes | bytearray) else bytes(packet)
        return wire.decode_rpyt(bytes(payload))
    except (ValueError, TypeError, struct.error) as exc:  # no legacy setpoint can carry it
        return wire.Undecoded(wire.PORT_COMMANDER, 0, f"not a legacy setpoint: {exc}")


class FirmwarePackets:
    """Applies received packets to the plant's firmware rows (one instance per plant)."""

    def __init__(self, settings: FirmwareSettings) -> None:
        self.settings = settings
        self.high_level = HighLevelCommander(settings)

    def apply(
        self,
        name: str,
        packet: Packet,
        z_row: np.ndarray,
        u_row: np.ndarray,
        h_row: np.ndarray,
        t_s: float,
    ) -> list[PlantEvent]:
        """Apply one packet for vehicle ``name`` at plant time t_s [s]; its events."""
        got = decode_packet(packet)
        if isinstance(got, wire.Rpyt):
            return self._setpoint(name, got, z_row, u_row, h_row, t_s)
        if isinstance(got, wire.ParamWrite):
            return self._param(name, got, z_row, h_row, t_s)
        if isinstance(got, wire.EmergencyStop):
            return self._stop(name, z_row, t_s, f"emergency stop ({got.source} port)")
        if isinstance(got, wire.EmergencyStopWatchdog):
            first = z_row[_Z_ES_WD] < 0.0
            z_row[_Z_ES_WD] = 0.0
            detail = f"emergency-stop watchdog armed: {self.settings.emergency_stop_watchdog_s} s"
            return [PlantEvent(t_s, name, "es_watchdog_armed", detail)] if first else []
        if isinstance(got, wire.StopSetpoint):
            self.high_level.low_level_setpoint(h_row)
            u_row[_U_PACKET] = (1.0, 0.0, 0.0, 0.0, 0.0)
            return []
        return self._high_level(name, got, z_row, h_row, t_s)

    def _high_level(self, name, got: wire.Decoded, z_row, h_row, t_s) -> list[PlantEvent]:
        hl = self.high_level
        if isinstance(got, wire.ExtPose):
            hl.pose(h_row, got.position_m, t_s, got.quaternion_xyzw, yaw_of(z_row[_X][QUAT]))
            return []
        if isinstance(got, wire.NotifySetpointStop):
            hl.notify_setpoint_stop(h_row)
            return []
        if isinstance(got, wire.HighLevelLand):
            return hl.land(name, h_row, z_row, got, t_s)
        if isinstance(got, wire.HighLevelStop):
            return hl.stop(name, h_row, got.group_mask, t_s)
        if isinstance(got, wire.HighLevelOther):
            detail = f"high-level command {got.command} is not modelled: ignored"
            return [PlantEvent(t_s, name, "not_modelled", detail)]
        if isinstance(got, wire.Undecoded) and got.reason != "not modelled":
            detail = f"port {got.port} channel {got.channel}: {got.reason}"
            return [PlantEvent(t_s, name, "bad_command", detail)]
        return []

    def _setpoint(self, name, values, z_row, u_row, h_row, t_s) -> list[PlantEvent]:
        if z_row[_Z_ESTOP]:
            return []
        self.high_level.low_level_setpoint(h_row)
        got = receive_rpyt(values, self.settings)
        if isinstance(got, str):
            kind = "nan_command" if got.startswith("non-finite") else "bad_command"
            return [PlantEvent(t_s, name, kind, f"rejected: {got}")]
        p, q, r = got.values
        u_row[_U_PACKET] = (1.0, p, q, r, got.thrust_ratio)
        if got.zero_thrust:
            z_row[_Z_LOCKED] = 0.0
            u_row[_U_WARNED] = 0.0
        elif z_row[_Z_LOCKED] and not u_row[_U_WARNED]:
            u_row[_U_WARNED] = 1.0
            detail = "thrust ignored until a setpoint with thrust 0 (boot or watchdog stop)"
            return [PlantEvent(t_s, name, "thrust_locked", detail)]
        return []

    def _param(self, name, write: wire.ParamWrite, z_row, h_row, t_s) -> list[PlantEvent]:
        if write.value is None or write.name not in PARAM_ID:
            return [PlantEvent(t_s, name, "bad_command", f"write to unknown {write.name}")]
        axis = _STAB_AXES.get(write.name)
        if axis is not None:
            angle = int(write.value) == ANGLE
            z_row[_Z_ANGLE.start + axis] = 1.0 if angle else 0.0
            mode = "angle" if angle else "rate"
            return [PlantEvent(t_s, name, "param_set", f"{write.name} = {write.value:g} ({mode})")]
        if write.name == "stabilizer.estimator":
            self.high_level.select_estimator(h_row, write.value, yaw_of(z_row[_X][QUAT]))
            kind = "Kalman: fuses external poses" if int(write.value) == KALMAN else "no poses"
            return [PlantEvent(t_s, name, "param_set", f"{write.name} = {write.value:g} ({kind})")]
        if write.name == "stabilizer.stop" and write.value:
            return self._stop(name, z_row, t_s, "emergency stop (stabilizer.stop)")
        if write.name == "stabilizer.controller" and int(write.value) not in (0, 1):
            detail = f"controller {write.value:g} is not modelled: the plant flies the PID"
            return [PlantEvent(t_s, name, "not_modelled", detail)]
        return []

    def _stop(self, name, z_row, t_s, why: str) -> list[PlantEvent]:
        if z_row[_Z_ESTOP]:
            return []
        z_row[_Z_ESTOP] = 1.0
        return [PlantEvent(t_s, name, "emergency_stop", f"{why}: locked, reboot required")]
