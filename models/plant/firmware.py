"""The onboard firmware of a simulated Crazyflie (bitcraze/crazyflie-firmware, cf2 platform).

Two halves:

- :func:`receive_rpyt` (numpy side, once per commander packet, decoded by
  models.plant.firmware_wire): what crtp_commander_rpyt.c does with a legacy setpoint.
  Roll is read on the body x axis; pitch is the firmware's legacy pitch (nose up positive:
  the rate loop tracks it on ``-gyro.y``, controller_pid.c), so the body y rate is
  q = -rad(pitch); in rate mode the yaw value is negated on reception ("legacy rate input is
  inverted") and tracked on gyro.z, so r = -rad(yaw). Thrust: below MIN_THRUST = 1000 counts
  it is 0, above it clamped to MAX_THRUST = 60000; a raw 0 releases the thrust lock (the
  plant applies that on receipt). A packet with a non-finite value or a rate beyond
  ``max_rate_setpoint_deg_s`` is rejected and the previous setpoint kept (a model choice:
  the firmware itself would use it).
- :func:`firmware_sym` (casadi, fused into the compiled step, every physics step, its
  controller part on controller ticks): the commander watchdog (supervisor.c: no setpoint for
  0.5 s: level out with roll = pitch = 0, yaw rate 0 and the last thrust; 2 s: motors off and
  thrust locked), the thrust lock (thrust ignored until a setpoint with raw thrust 0 arrives,
  after boot and after the watchdog stop), angle mode (flightmode.stabModeRoll/Pitch = ANGLE,
  the boot default: roll and pitch are angle setpoints [deg] for the attitude loop, so a
  body-rate command read in angle mode tilts the vehicle), the supervisor's lock after an
  emergency stop (motors off until a reboot, i.e. a new plant state) and the emergency-stop
  watchdog (supervisor.c: once a notification arrived, no notification for
  ``emergency_stop_watchdog_s`` is an emergency stop), the yaw-rate integration into a
  yaw-angle setpoint, the attitude and rate PIDs of controller_pid.c, the legacy power
  distribution (power_distribution_quadrotor.c: quad X, thrust reduced equally when a motor
  would exceed full scale, each motor clamped to [0, full]), the build's thrust map
  (motors.c motorsCompensateBatteryVoltage: one count is THRUST_MAX / 65535 N per motor,
  and a motor asked for less than THRUST_MIN does not spin; without battery compensation the
  PWM curve), and the tumble check (tilt beyond 60 deg for 1 s or upside down for 0.1 s cuts
  the motors for good).

When the commanded thrust is zero (or the motors are off) the PIDs are reset and the yaw
setpoint follows the measured yaw, as controller_pid.c does. The thrust constants come from
the plant's own firmware settings (models.plant.settings.FirmwareSettings.build), never from
the ground's calibration: a ground station with a wrong calibration makes the vehicle sag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from models.plant.firmware_wire import Rpyt
from models.plant.layout import MODE_LEVEL, MODE_LOCKED, MODE_OFF, MODE_RATE
from models.plant.settings import FirmwareSettings
from models.plant.vehicle import VehicleSpec

COUNTS_FULL_SCALE = 65535
"""Thrust counts of a fully open motor (uint16 maximum)."""
MIN_THRUST_COUNTS = 1000
"""crtp_commander_rpyt.c MIN_THRUST: smaller raw thrust is read as 0."""
MAX_THRUST_COUNTS = 60000
"""crtp_commander_rpyt.c MAX_THRUST: larger raw thrust is clamped to this."""

# Normalised per-motor thrust curve f / f_max = (a u^2 + b u) / (a + b) of firmware without
# battery compensation, u = PWM ratio (Foerster 2015, Crazyflie system identification:
# a = 0.091492681, b = 0.067673604 N for u in [0, 1]).
_PWM_A = 0.091492681
_PWM_B = 0.067673604


@dataclass(frozen=True)
class ReceivedSetpoint:
    """A legacy setpoint as the firmware keeps it.

    ``values``: (roll, pitch, yaw rate) in the plant's body axes, rad (roll and pitch angles
    in angle mode) or rad/s; ``thrust_ratio`` in [0, 1] after the clamp and floor;
    ``zero_thrust``: the raw thrust was 0 (releases the thrust lock).
    """

    values: tuple[float, float, float]
    thrust_ratio: float
    zero_thrust: bool

    @property
    def rates_rad_s(self) -> tuple[float, float, float]:
        """The values as body rates (their meaning in rate mode)."""
        return self.values


def thrust_counts_kept(raw: int) -> int:
    """The thrust the RPYT decoder keeps: below 1000 counts 0, else at most 60000."""
    if raw < MIN_THRUST_COUNTS:
        return 0
    return min(raw, MAX_THRUST_COUNTS)


def receive_rpyt(values: Rpyt, settings: FirmwareSettings) -> ReceivedSetpoint | str:
    """The setpoint the firmware derives from a legacy packet, or why it is rejected."""
    roll, pitch, yaw = values.roll, values.pitch, values.yaw
    if not (math.isfinite(roll) and math.isfinite(pitch) and math.isfinite(yaw)):
        return f"non-finite value in {(roll, pitch, yaw)!r}"
    limit = settings.max_rate_setpoint_deg_s
    if abs(roll) > limit or abs(pitch) > limit or abs(yaw) > limit:
        return f"value beyond {limit} deg/s in {(roll, pitch, yaw)!r}"
    thrust = int(values.thrust)
    if not 0 <= thrust <= COUNTS_FULL_SCALE:
        return f"thrust {thrust} outside 0..{COUNTS_FULL_SCALE}"
    body = (math.radians(roll), -math.radians(pitch), -math.radians(yaw))
    ratio = thrust_counts_kept(thrust) / COUNTS_FULL_SCALE
    return ReceivedSetpoint(body, ratio, thrust == 0)


def motor_thrust_fraction(ratio, battery_compensated: bool):
    """f / THRUST_MAX for a motor command ratio u = counts / 65535 in [0, 1] (numpy or casadi)."""
    if battery_compensated:
        return ratio
    return (_PWM_A * ratio * ratio + _PWM_B * ratio) / (_PWM_A + _PWM_B)


def hover_ratio(thrust_per_motor_n: float, fw: FirmwareSettings) -> float:
    """The command ratio u whose motor thrust is ``thrust_per_motor_n`` [N] on this build."""
    fraction = min(max(thrust_per_motor_n / fw.thrust_max_per_motor_n, 0.0), 1.0)
    if fw.battery_compensated:
        return fraction
    a, b = _PWM_A / (_PWM_A + _PWM_B), _PWM_B / (_PWM_A + _PWM_B)
    return (-b + math.sqrt(b * b + 4.0 * a * fraction)) / (2.0 * a)


def euler_sym(q: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Roll, pitch, yaw [rad] (ZYX) of an xyzw quaternion."""
    qx, qy, qz, qw = q[0], q[1], q[2], q[3]
    roll = ca.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    pitch = ca.asin(ca.fmin(ca.fmax(2 * (qw * qy - qz * qx), -1.0), 1.0))
    yaw = ca.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def _wrap(angle):
    return ca.atan2(ca.sin(angle), ca.cos(angle))


def _clamp(x, limit):
    return ca.fmin(ca.fmax(x, -limit), limit)


def _pid(error, integral, previous, dt, kp, ki, kd, limit):
    """One firmware PID update (derivative of the error) -> (output, integral)."""
    integral = _clamp(integral + error * dt, limit)
    out = kp * error + ki * integral + kd * (error - previous) / dt
    return out, integral


def mixer_sym(ratio, torque_nm: ca.SX, spec: VehicleSpec, fw: FirmwareSettings) -> ca.SX:
    """Rotor thrust commands [N] (M1..M4) for a thrust ratio and a body torque [N m].

    Quad X, x forward, y left: M1 front right, M2 back right, M3 back left, M4 front left;
    M1 and M3 turn clockwise (seen from above), so their drag torque yaws the body positive.
    The build's THRUST_MAX is full scale; with battery compensation a motor asked for less
    than THRUST_MIN gets ratio 0 (motors.c).
    """
    a = spec.half_diagonal_m
    kappa = spec.params.yaw_moment_per_thrust_m
    full = fw.thrust_max_per_motor_n
    tx, ty, tz = torque_nm[0], torque_nm[1], torque_nm[2]
    signs_x, signs_y, signs_z = (-1, -1, 1, 1), (-1, 1, 1, -1), (1, -1, 1, -1)
    ratios = [
        ratio + 0.25 * (sx * tx / a + sy * ty / a + sz * tz / kappa) / full
        for sx, sy, sz in zip(signs_x, signs_y, signs_z, strict=True)
    ]
    excess = ca.fmax(ca.fmax(ca.fmax(ratios[0], ratios[1]), ca.fmax(ratios[2], ratios[3])) - 1, 0)
    limit = spec.params.max_thrust_per_motor_n
    cmds = []
    for u in ratios:
        u = ca.fmin(ca.fmax(u - excess, 0.0), 1.0)
        f = full * motor_thrust_fraction(u, fw.battery_compensated)
        if fw.battery_compensated:
            f = ca.if_else(f < fw.thrust_min_per_motor_n, 0.0, f)
        cmds.append(ca.fmin(f, limit))
    return ca.vertcat(*cmds)


def firmware_sym(
    z: dict,
    u: dict,
    tick: ca.SX,
    spec: VehicleSpec,
    fw: FirmwareSettings,
    dt,
    dt_ctrl,
    gyro_error: ca.SX | None = None,
) -> dict:
    """One physics step of the firmware -> dict of the updated firmware fields of Z.

    ``z`` and ``u`` map layout field names to casadi columns of one vehicle; the controller
    part runs where ``tick`` is 1. ``gyro_error`` [rad/s, body] is what the gyro adds to the
    true body rate the rate loop tracks (models.plant.onboard_noise).
    """
    rc = fw.rate_controller
    fresh = u["fresh"]
    sp_rates = ca.if_else(fresh, u["rates"], z["sp_rates"])
    sp_ratio = ca.if_else(fresh, u["ratio"], z["sp_ratio"])
    age = ca.if_else(fresh, 0.0, z["age"] + dt)
    locked = ca.fmax(z["locked"], age > fw.watchdog_off_s)  # unlocking is done on receipt
    es_wd = ca.if_else(z["es_wd"] >= 0.0, z["es_wd"] + dt, z["es_wd"])
    estop = ca.fmax(z["estop"], es_wd > fw.emergency_stop_watchdog_s)

    q, w = z["x"][6:10], z["x"][10:13]
    if gyro_error is not None:
        w = w + gyro_error
    roll, pitch, yaw = euler_sym(q)
    cos_tilt = 1 - 2 * (q[0] * q[0] + q[1] * q[1])
    tilt_t = ca.if_else(
        cos_tilt < math.cos(math.radians(fw.tumble_tilt_deg)), z["tilt_t"], -dt_ctrl
    )
    upside_t = ca.if_else(cos_tilt < 0.0, z["upside_t"], -dt_ctrl)
    tilt_t, upside_t = tilt_t + dt_ctrl, upside_t + dt_ctrl
    tumbled = (tilt_t >= fw.tumble_tilt_s - 1e-9) + (upside_t >= fw.upside_down_s - 1e-9)
    crashed = ca.fmax(z["crashed"], ca.fmin(tumbled, 1.0))

    off = ca.fmin(crashed + (age > fw.watchdog_off_s) + locked + estop, 1.0)
    level = age > fw.watchdog_level_s
    mode = ca.if_else(
        estop, MODE_LOCKED, ca.if_else(off, MODE_OFF, ca.if_else(level, MODE_LEVEL, MODE_RATE))
    )
    ratio = ca.if_else(off, 0.0, sp_ratio)
    yaw_rate_sp = ca.if_else(level, 0.0, sp_rates[2])
    yaw_des = _wrap(z["yaw_des"] + yaw_rate_sp * dt_ctrl)

    # the attitude loop holds roll and pitch when levelling (target 0) or in angle mode
    # (target the setpoint's angle); otherwise the setpoint is the rate itself
    held = [ca.fmax(level, z["angle_mode"][k]) for k in range(2)]
    targets = [ca.if_else(level, 0.0, sp_rates[k]) for k in range(2)]
    att_err = ca.vertcat(targets[0] - roll, targets[1] - pitch, _wrap(yaw_des - yaw))
    att_out, att_int = [], []
    for k in range(3):
        o, i = _pid(
            att_err[k],
            z["att_int"][k],
            z["att_err"][k],
            dt_ctrl,
            rc.attitude_kp_1_s[k],
            rc.attitude_ki_1_s2[k],
            rc.attitude_kd[k],
            rc.attitude_integral_limit_rad[k],
        )
        att_out.append(o)
        att_int.append(i if k == 2 else ca.if_else(held[k], i, 0.0))
    rate_des = ca.vertcat(
        ca.if_else(held[0], att_out[0], sp_rates[0]),
        ca.if_else(held[1], att_out[1], sp_rates[1]),
        att_out[2],
    )
    rate_err = rate_des - w
    inertia = spec.params.inertia_kg_m2
    torque, rate_int = [], []
    for k in range(3):
        o, i = _pid(
            rate_err[k],
            z["rate_int"][k],
            z["rate_err"][k],
            dt_ctrl,
            rc.kp_1_s[k],
            rc.ki_1_s2[k],
            rc.kd[k],
            rc.integral_limit_rad[k],
        )
        torque.append(inertia[k] * o)
        rate_int.append(i)
    motor_cmd = mixer_sym(ratio, ca.vertcat(*torque), spec, fw)

    idle = ratio <= 0.0
    zeros3 = ca.SX.zeros(3)
    new = {
        "motor_cmd": ca.if_else(idle, ca.SX.zeros(4), motor_cmd),
        "rate_int": ca.if_else(idle, zeros3, ca.vertcat(*rate_int)),
        "rate_err": ca.if_else(idle, zeros3, rate_err),
        "att_int": ca.if_else(idle, zeros3, ca.vertcat(*att_int)),
        "att_err": ca.if_else(idle, zeros3, att_err),
        "yaw_des": ca.if_else(idle, yaw, yaw_des),
        "tilt_t": tilt_t,
        "upside_t": upside_t,
        "crashed": crashed,
        "estop": estop,
        "mode": mode,
    }
    out = {name: ca.if_else(tick, value, z[name]) for name, value in new.items()}
    out.update(
        sp_rates=sp_rates, sp_ratio=sp_ratio, age=age, locked=locked, es_wd=es_wd,
        angle_mode=z["angle_mode"],
    )  # fmt: skip
    return out
