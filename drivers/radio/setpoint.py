"""The ground's side of the Crazyflie wire format: a (thrust, body-rate) command as the
arguments of cflib's ``commander.send_setpoint``, and the thrust calibration behind it.

cflib 0.1.34 ``commander.send_setpoint(roll, pitch, yawrate, thrust)`` sends a CRTP packet on
port 3 channel 0 with payload ``struct.pack('<fffH', roll, -pitch, yawrate, thrust)`` (it
negates pitch; cflib/crazyflie/commander.py). With the firmware's PID controller in rate mode
(``flightmode.stabModeRoll = stabModePitch = 0``, which the radio link writes and reads back
before flight) the legacy commander (crtp_commander_rpyt.c) and controller_pid.c then give:

- roll [deg/s] -> the roll-rate setpoint, tracked on gyro.x (body x): p = rad(roll);
- pitch [deg/s] -> the wire carries -pitch, the firmware's legacy pitch axis is -gyro.y, so
  body y tracks q = rad(pitch);
- yawrate [deg/s] -> the firmware negates it ("legacy rate input is inverted") and tracks it
  on gyro.z, so body z tracks r = -rad(yawrate);
- thrust [counts 0..65535] -> below 1000 read as 0, above 60000 clamped; on a battery-
  compensated build one count is THRUST_MAX / 65535 N per motor (motors.c), so the collective
  thrust is T = 4 THRUST_MAX c / 65535 [N] (THRUST_MAX: platform_defaults_cf2.h).

Hence, for body rates (p, q, r) [rad/s]: ``send_setpoint(deg(p), deg(q), -deg(r), c)``. The
signs are checked on the bench by ``python -m tools.bench_signs`` (docs/hardware.md).
``bytes(setpoint)`` is the packet payload exactly as cflib packs it (cflib's own Commander
does the packing). The simulated firmware reads it with its own decoder
(models.plant.firmware_wire), never with an inverse of this encoder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from models.schema import bounded

COUNTS_FULL_SCALE = 65535
"""Thrust counts of a fully open motor command (uint16 maximum)."""
FIRMWARE_THRUST_MAX_COUNTS = 60000
"""The RPYT decoder clamps the thrust command to this many counts."""
FIRMWARE_THRUST_MIN_COUNTS = 1000
"""Thrust commands below this many counts are read as zero by the RPYT decoder."""

# Normalised per-motor thrust curve f / f_max = (a u^2 + b u) / (a + b) of firmware without
# battery compensation, u = counts / 65535 (Foerster 2015 Crazyflie system identification:
# a = 0.091492681, b = 0.067673604 N for u in [0, 1]).
_PWM_A = 0.091492681
_PWM_B = 0.067673604


@dataclass(frozen=True)
class Setpoint:
    """The four arguments of cflib ``commander.send_setpoint`` (firmware units).

    roll, pitch, yawrate in deg/s (rate mode), thrust in counts (integer, 0..65535).
    ``bytes(sp)`` is the CRTP payload cflib sends for them (port 3, channel 0).
    """

    roll: float
    pitch: float
    yawrate: float
    thrust: int

    def __bytes__(self) -> bytes:
        return commander_payload(self)


class _Capture:
    """Stands in for a Crazyflie: keeps the packet cflib's Commander would send."""

    def __init__(self) -> None:
        self.packet = None

    def send_packet(self, pk) -> None:
        self.packet = pk


def commander_packet(sp: Setpoint) -> tuple[int, bytes]:
    """(CRTP header byte, payload) of ``sp`` as cflib's ``commander.send_setpoint`` packs it."""
    from cflib.crazyflie.commander import Commander  # cflib stays out of config imports

    capture = _Capture()
    Commander(capture).send_setpoint(sp.roll, sp.pitch, sp.yawrate, sp.thrust)
    return capture.packet.get_header(), bytes(capture.packet.data)


def commander_payload(sp: Setpoint) -> bytes:
    """The payload of ``sp`` as cflib's ``commander.send_setpoint`` packs it."""
    return commander_packet(sp)[1]


@dataclass(frozen=True)
class ThrustCalibration:
    """How one vehicle's firmware turns thrust counts into newtons, and back.

    ``firmware`` is the version string (e.g. "2026.04"); ``max_thrust_per_motor_n`` the
    firmware's THRUST_MAX [N] (0.12 with 2.1+ props, 0.18 with the thrust upgrade kit);
    ``device_type`` the platform it reports (e.g. "Crazyflie 2.1"; empty: not recorded).
    ``battery_compensated`` selects the linear map of current firmware (True) or the quadratic
    PWM curve of older firmware (False). ``command_map`` "max_thrust" uses that firmware map,
    c = T / (4 THRUST_MAX) * 65535; "counts_per_newton" a bench fit c = counts_per_newton T.
    This is also the ``[vehicles.<name>.thrust]`` table of the config.
    """

    firmware: str = bounded(doc="crazyflie-firmware release, e.g. 2026.04")
    max_thrust_per_motor_n: float = bounded(gt=0.0, le=2.0, doc="per-motor maximum, N")
    battery_compensated: bool = bounded(
        True, doc="firmware scales motor output with battery voltage"
    )
    command_map: Literal["max_thrust", "counts_per_newton"] = bounded(
        "max_thrust", doc="max_thrust: c = T / (4 max) * 65535; counts_per_newton: c = k T"
    )
    counts_per_newton: float = bounded(0.0, ge=0.0, le=1e6, doc="k, counts/N (bench fit)")
    device_type: str = bounded("", doc="platform the firmware reports; empty: not recorded")

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_thrust_per_motor_n) and self.max_thrust_per_motor_n > 0):
            raise ValueError(
                f"max_thrust_per_motor_n must be a positive number, got "
                f"{self.max_thrust_per_motor_n!r}"
            )

    def firmware_mismatch(self, release: str, device_type: str) -> str:
        """Why this record does not hold for a vehicle whose firmware reports ``release`` and
        ``device_type`` ("" when it holds): the thrust constant is a compile-time choice of
        the build, so a record is only good for the firmware it was made with."""
        if release != self.firmware:
            said = f"reports firmware {release!r}" if release else "does not report its firmware"
            return f"{said}, calibrated for {self.firmware!r}"
        if self.device_type and device_type != self.device_type:
            return f"is a {device_type!r}, calibrated as a {self.device_type!r}"
        return ""

    def newtons_to_counts(self, thrust_n: float) -> float:
        """Thrust command for a collective ``thrust_n`` [N], before rounding and the clamp."""
        if self.command_map == "counts_per_newton":
            return self.counts_per_newton * max(thrust_n, 0.0)
        fraction = max(thrust_n, 0.0) / (4.0 * self.max_thrust_per_motor_n)
        ratio = fraction if self.battery_compensated else _inverse_pwm_curve(min(fraction, 1.0))
        return ratio * COUNTS_FULL_SCALE

    def motor_fraction(self, ratio: float) -> float:
        """Per-motor thrust as a fraction of THRUST_MAX for a command ratio in [0, 1]."""
        return motor_thrust_fraction(ratio, self.battery_compensated)

    def counts(self, thrust_n: float) -> int:
        """Thrust counts (0..60000) that command a collective thrust [N], rounded, clamped."""
        if not math.isfinite(thrust_n):
            raise ValueError(f"thrust must be finite, got {thrust_n!r}")
        return int(min(round(self.newtons_to_counts(thrust_n)), FIRMWARE_THRUST_MAX_COUNTS))

    def newtons(self, counts: int) -> float:
        """Collective thrust [N] the firmware produces for a received thrust command."""
        ratio = firmware_thrust_counts(counts) / COUNTS_FULL_SCALE
        return 4.0 * self.max_thrust_per_motor_n * self.motor_fraction(ratio)


def motor_thrust_fraction(ratio, battery_compensated: bool):
    """f / THRUST_MAX for a motor command ratio u = counts / 65535 in [0, 1] (numpy or casadi)."""
    if battery_compensated:
        return ratio
    return (_PWM_A * ratio * ratio + _PWM_B * ratio) / (_PWM_A + _PWM_B)


def _inverse_pwm_curve(fraction: float) -> float:
    a, b = _PWM_A / (_PWM_A + _PWM_B), _PWM_B / (_PWM_A + _PWM_B)
    return (-b + math.sqrt(b * b + 4.0 * a * fraction)) / (2.0 * a)


def firmware_thrust_counts(counts: int) -> int:
    """What the ground expects the legacy commander to keep of a thrust: below 1000 counts
    0, else at most 60000 (crtp_commander_rpyt.c MIN_THRUST / MAX_THRUST)."""
    if counts < FIRMWARE_THRUST_MIN_COUNTS:
        return 0
    return min(counts, FIRMWARE_THRUST_MAX_COUNTS)


def encode_setpoint(
    thrust_n: float, body_rates_rad_s: tuple[float, float, float], calibration: ThrustCalibration
) -> Setpoint:
    """The send_setpoint arguments for a collective thrust [N] and body rates (p, q, r) [rad/s]."""
    p, q, r = (float(w) for w in body_rates_rad_s)
    if not all(math.isfinite(w) for w in (p, q, r)):
        raise ValueError(f"body rates must be finite, got {body_rates_rad_s!r}")
    return Setpoint(
        roll=math.degrees(p),
        pitch=math.degrees(q),
        yawrate=-math.degrees(r),
        thrust=calibration.counts(thrust_n),
    )
