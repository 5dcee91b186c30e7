"""The onboard firmware of a simulated Crazyflie (FACTS.md sections 5 and 11).

Two halves:

- :func:`receive_setpoint` (numpy side, once per packet): what the RPYT commander does with a
  ``send_setpoint`` packet in rate mode: validation (a non-finite or out-of-range packet is
  rejected and the previous setpoint kept), the sign conventions of
  drivers.radio.setpoint, the thrust clamp to 60000 counts and the 1000-count floor; a raw
  thrust of 0 releases the thrust lock right away (the plant applies it on receipt);
- :func:`firmware_sym` (casadi, fused into the compiled step, runs every physics step, its
  controller part only on controller ticks): the watchdog (no setpoint for 0.5 s: level with
  roll = pitch = 0, yaw rate 0 and the last thrust; 2 s: motors off and thrust locked), the
  thrust lock (thrust ignored until a setpoint with raw thrust 0 arrives, after boot and
  after the watchdog stop), the yaw-rate integration into a yaw-angle setpoint, the
  attitude and rate PIDs of controller_pid, the legacy power distribution (quad X, thrust
  reduced equally when a motor would exceed full scale, each motor clamped to [0, full]),
  the battery-compensated or PWM thrust map, and the tumble check (tilt beyond 60 deg for
  1 s or upside down for 0.1 s cuts the motors for good).

When the commanded thrust is zero (or the motors are off) the PIDs are reset and the yaw
setpoint follows the measured yaw, as controller_pid does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from drivers.radio.setpoint import (
    COUNTS_FULL_SCALE,
    Setpoint,
    cflib_wire_values,
    firmware_body_rates,
    firmware_thrust_counts,
    motor_thrust_fraction,
)
from models.plant.layout import MODE_LEVEL, MODE_OFF, MODE_RATE
from models.plant.settings import FirmwareSettings
from models.plant.vehicle import VehicleSpec

_INTEGER = (int, np.integer)
_NUMBER = (float, int, np.floating, np.integer)


@dataclass(frozen=True)
class ReceivedSetpoint:
    """A packet as the firmware keeps it: body-rate setpoint [rad/s], thrust ratio in [0, 1]."""

    rates_rad_s: tuple[float, float, float]
    thrust_ratio: float
    zero_thrust: bool


def receive_setpoint(sp: Setpoint, settings: FirmwareSettings) -> ReceivedSetpoint | str:
    """Decode a setpoint packet, or return why it is rejected (a short reason)."""
    roll, pitch, yawrate, thrust = sp.roll, sp.pitch, sp.yawrate, sp.thrust
    values = (roll, pitch, yawrate)
    if not (
        isinstance(roll, _NUMBER) and isinstance(pitch, _NUMBER) and isinstance(yawrate, _NUMBER)
    ):
        return f"non-numeric rate in {values!r}"
    if not (math.isfinite(roll) and math.isfinite(pitch) and math.isfinite(yawrate)):
        return f"non-finite rate in {values!r}"
    limit = settings.max_rate_setpoint_deg_s
    if abs(roll) > limit or abs(pitch) > limit or abs(yawrate) > limit:
        return f"rate beyond {limit} deg/s in {values!r}"
    if isinstance(thrust, bool) or not isinstance(thrust, _INTEGER):
        return f"thrust {thrust!r} is not an integer count"
    if not 0 <= thrust <= COUNTS_FULL_SCALE:
        return f"thrust {thrust} outside 0..{COUNTS_FULL_SCALE}"
    rates = firmware_body_rates(cflib_wire_values(sp))
    ratio = firmware_thrust_counts(int(thrust)) / COUNTS_FULL_SCALE
    return ReceivedSetpoint(rates, ratio, int(thrust) == 0)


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


def mixer_sym(ratio, torque_nm: ca.SX, spec: VehicleSpec) -> ca.SX:
    """Rotor thrust commands [N] (M1..M4) for a thrust ratio and a body torque [N m].

    Quad X, x forward, y left: M1 front right, M2 back right, M3 back left, M4 front left;
    M1 and M3 turn clockwise (seen from above), so their drag torque yaws the body positive.
    """
    a = spec.half_diagonal_m
    kappa = spec.params.yaw_moment_per_thrust_m
    full = spec.calibration.max_thrust_per_motor_n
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
        f = full * motor_thrust_fraction(u, spec.calibration.battery_compensated)
        cmds.append(ca.fmin(f, limit))
    return ca.vertcat(*cmds)


def firmware_sym(
    z: dict, u: dict, tick: ca.SX, spec: VehicleSpec, fw: FirmwareSettings, dt, dt_ctrl
) -> dict:
    """One physics step of the firmware -> dict of the updated firmware fields of Z.

    ``z`` and ``u`` map layout field names to casadi columns of one vehicle; the controller
    part runs where ``tick`` is 1.
    """
    rc = fw.rate_controller
    fresh = u["fresh"]
    sp_rates = ca.if_else(fresh, u["rates"], z["sp_rates"])
    sp_ratio = ca.if_else(fresh, u["ratio"], z["sp_ratio"])
    age = ca.if_else(fresh, 0.0, z["age"] + dt)
    locked = ca.fmax(z["locked"], age > fw.watchdog_off_s)  # unlocking is done on receipt

    q, w = z["x"][6:10], z["x"][10:13]
    roll, pitch, yaw = euler_sym(q)
    cos_tilt = 1 - 2 * (q[0] * q[0] + q[1] * q[1])
    tilt_t = ca.if_else(
        cos_tilt < math.cos(math.radians(fw.tumble_tilt_deg)), z["tilt_t"], -dt_ctrl
    )
    upside_t = ca.if_else(cos_tilt < 0.0, z["upside_t"], -dt_ctrl)
    tilt_t, upside_t = tilt_t + dt_ctrl, upside_t + dt_ctrl
    tumbled = (tilt_t >= fw.tumble_tilt_s - 1e-9) + (upside_t >= fw.upside_down_s - 1e-9)
    crashed = ca.fmax(z["crashed"], ca.fmin(tumbled, 1.0))

    off = ca.fmin(crashed + (age > fw.watchdog_off_s) + locked, 1.0)
    level = age > fw.watchdog_level_s
    mode = ca.if_else(off, MODE_OFF, ca.if_else(level, MODE_LEVEL, MODE_RATE))
    ratio = ca.if_else(off, 0.0, sp_ratio)
    yaw_rate_sp = ca.if_else(level, 0.0, sp_rates[2])
    yaw_des = _wrap(z["yaw_des"] + yaw_rate_sp * dt_ctrl)

    att_err = ca.vertcat(-roll, -pitch, _wrap(yaw_des - yaw))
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
        att_int.append(i if k == 2 else ca.if_else(level, i, 0.0))
    rate_des = ca.vertcat(
        ca.if_else(level, att_out[0], sp_rates[0]),
        ca.if_else(level, att_out[1], sp_rates[1]),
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
    motor_cmd = mixer_sym(ratio, ca.vertcat(*torque), spec)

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
        "mode": mode,
    }
    out = {name: ca.if_else(tick, value, z[name]) for name, value in new.items()}
    out.update(sp_rates=sp_rates, sp_ratio=sp_ratio, age=age, locked=locked)
    return out
