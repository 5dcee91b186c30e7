"""Ground-side encoding of a (thrust, body-rate) command into cflib's ``send_setpoint``.

cflib 0.1.34 ``commander.send_setpoint(roll, pitch, yawrate, thrust)`` packs
``struct.pack('<fffH', roll, -pitch, yawrate, thrust)`` (it negates pitch). With the firmware's
PID controller in rate mode (``flightmode.stabModeRoll = stabModePitch = 0``) the RPYT decoder
(crtp_commander_rpyt.c) then reads (FACTS.md section 5; inference from code, to be checked on a
bench by logging gyro.x/y/z with props off):

- roll   [deg/s] -> roll-rate setpoint, tracked on gyro.x (body x): p = rad(roll);
- pitch  [deg/s] -> the wire carries -pitch; the firmware's pitch axis is -gyro.y, so body y
  tracks q = rad(pitch);
- yawrate [deg/s] -> the firmware negates it and integrates it into a yaw-angle setpoint, so
  body z tracks r = -rad(yawrate);
- thrust [counts 0..65535] -> clamped to 60000, below 1000 read as 0; on battery-compensated
  firmware one count is THRUST_MAX / 65535 newtons per motor, so the collective thrust is
  T = 4 THRUST_MAX c / 65535 [N].

Hence, for body rates (p, q, r) [rad/s]: ``send_setpoint(deg(p), deg(q), -deg(r), c)``.
The functions here are pure; :func:`decode_setpoint` is the inverse the firmware applies.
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
    """

    roll: float
    pitch: float
    yawrate: float
    thrust: int


@dataclass(frozen=True)
class ThrustCalibration:
    """How one vehicle's firmware turns thrust counts into newtons, and back.

    ``firmware`` is the version string (e.g. "2026.04"); ``max_thrust_per_motor_n`` the
    firmware's THRUST_MAX [N] (0.12 with 2.1+ props, 0.18 with the thrust upgrade kit);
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

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_thrust_per_motor_n) and self.max_thrust_per_motor_n > 0):
            raise ValueError(
                f"max_thrust_per_motor_n must be a positive number, got "
                f"{self.max_thrust_per_motor_n!r}"
            )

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
    """The thrust the RPYT decoder keeps: clamped to 60000, below 1000 counts read as 0."""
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


def cflib_wire_values(sp: Setpoint) -> tuple[float, float, float, int]:
    """What cflib 0.1.34 packs for ``send_setpoint`` (``'<fffH'``): pitch negated."""
    return (sp.roll, -sp.pitch, sp.yawrate, sp.thrust)


def firmware_body_rates(wire: tuple[float, float, float, int]) -> tuple[float, float, float]:
    """Body-rate setpoint (p, q, r) [rad/s] the firmware derives from the wire values.

    The roll rate is tracked on gyro.x; the firmware's pitch axis is -gyro.y; the firmware
    negates the yaw rate of this packet and tracks it on gyro.z.
    """
    roll, pitch, yawrate, _ = wire
    return (math.radians(roll), -math.radians(pitch), -math.radians(yawrate))


def decode_setpoint(
    sp: Setpoint, calibration: ThrustCalibration
) -> tuple[float, tuple[float, float, float]]:
    """The firmware's reading of a setpoint: (collective thrust [N], body rates [rad/s])."""
    wire = cflib_wire_values(sp)
    return calibration.newtons(sp.thrust), firmware_body_rates(wire)
