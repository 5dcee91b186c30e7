"""What the simulated firmware's log variables read (names of models.plant.firmware_toc.LOGS).

Computed from the plant's true state and firmware fields, in the firmware's units and axes:
``gyro.*`` the body rates [deg/s]; ``acc.*`` the specific force in the body frame [g]
(velocity differences between calls); ``stabilizer.roll/pitch/yaw`` [deg] with the
firmware's legacy pitch (nose up positive, the negative of the right-handed pitch);
``stateEstimate.x/y/z/v*`` the true position and velocity (the estimator with perfect
motion capture), ``stateEstimate.q*/yaw`` [deg] and ``stabilizer.yaw`` the true attitude
turned about world z to the onboard yaw estimate (models.plant.firmware_hl.yaw_estimate:
counted from the heading at power-on until an external pose with an orientation arrives);
``controller.rollRate/pitchRate/yawRate`` the rate setpoint of the rate loop [deg/s] (pitch
legacy); ``controller.cmd_*`` the rate loop's outputs in the firmware's power-distribution
counts (power_distribution_quadrotor.c legacy mixer: roll = (m3 + m4 - m1 - m2) / 2, pitch =
(m1 + m4 - m2 - m3) / 2), computed from the body torque the plant's mixer commands, so
that cmd_roll > 0 is a torque about +x, cmd_pitch > 0 about -y (legacy pitch) and
cmd_yaw > 0 about -z (controller_pid.c negates the yaw output); ``supervisor.info`` the
supervisor bitfield
(supervisor.c: 1 can be armed, 2 armed, 4 auto-armed, 8 can fly, 16 flying, 32 tumbled,
64 locked, 128 crashed); ``pm.vbat`` the battery's terminal voltage [V] under the rotors'
collective thrust (models.plant.battery: it sags with the load and with the charge drawn,
integrated between calls) and ``pm.batteryLevel`` its state of charge [%].
"""

from __future__ import annotations

import math

import numpy as np

from models.plant import battery
from models.plant.firmware import COUNTS_FULL_SCALE
from models.plant.firmware_hl import yaw_estimate, yaw_of
from models.plant.layout import Z
from models.plant.settings import FirmwareSettings
from models.rotation import quat_multiply_components, rotation_components

_X, _CMD, _ERR, _MOTOR = Z["x"], Z["motor_cmd"], Z["rate_err"], Z["motor_n"]
_RATIO, _ESTOP, _CRASHED = Z.index("sp_ratio"), Z.index("estop"), Z.index("crashed")


class FirmwareLog:
    """Log values of every vehicle of a plant; keeps the previous velocities for ``acc`` and
    each vehicle's battery (charged to ``firmware.battery_v`` open-circuit at boot)."""

    def __init__(self, n: int, firmware: FirmwareSettings, gravity_m_s2: float = 9.81) -> None:
        self.firmware = firmware
        self.gravity = gravity_m_s2
        self._v: list[list[float]] = [[0.0, 0.0, 0.0] for _ in range(n)]
        self._t = [math.nan] * n
        self.battery_params = battery.BatteryParams(
            capacity_ah=firmware.battery_capacity_ah,
            internal_resistance_ohm=firmware.battery_resistance_ohm,
        )
        soc = battery.soc_of(firmware.battery_v, self.battery_params)
        self.batteries = [battery.BatteryState(soc=soc) for _ in range(n)]

    def battery_reading(self, z, i: int, dt_s: float) -> battery.BatteryReading:
        """Vehicle ``i``'s battery after ``dt_s`` [s] more at its present rotor thrust (``z``
        its Z row, an array or a list)."""
        thrust = float(sum(z[_MOTOR]))
        params = self.battery_params
        if dt_s > 0.0:
            self.batteries[i] = battery.step(self.batteries[i], thrust, dt_s, params)
        return battery.reading(self.batteries[i], thrust, params)

    def values(
        self, z: np.ndarray, i: int, t_s: float, h: np.ndarray | None = None
    ) -> dict[str, float]:
        """The log values of vehicle ``i`` from its Z row ``z`` (and its H row ``h``, the
        onboard estimate: None for the true yaw) at plant time ``t_s``."""
        # on Python floats: numpy scalars made this 0.25 ms a vehicle, at every mocap frame
        row = z.tolist()
        x = row[_X]
        p, v, q_true, w = x[0:3], x[3:6], x[6:10], x[10:13]
        true_yaw = yaw_of(q_true)
        yaw = true_yaw if h is None else yaw_estimate(h, true_yaw)
        half = 0.5 * (yaw - true_yaw)
        qx, qy, qz, qw = quat_multiply_components(
            (0.0, 0.0, math.sin(half), math.cos(half)), q_true
        )
        dt = t_s - self._t[i]
        power = self.battery_reading(row, i, dt if dt > 0.0 else 0.0)
        accel = [0.0, 0.0, 0.0]
        if dt > 1e-6:
            accel = [(a - b) / dt for a, b in zip(v, self._v[i], strict=True)]
        self._v[i], self._t[i] = v, t_s
        f = (accel[0], accel[1], accel[2] + self.gravity)
        r = rotation_components(q_true)  # body -> world rows: the body frame takes R^T f
        acc = [(r[0][k] * f[0] + r[1][k] * f[1] + r[2][k] * f[2]) / self.gravity
               for k in range(3)]  # fmt: skip
        roll = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
        pitch = math.asin(min(max(2 * (qw * qy - qz * qx), -1.0), 1.0))
        counts = COUNTS_FULL_SCALE / self.firmware.thrust_max_per_motor_n
        cmd = row[_CMD]
        m1, m2, m3, m4 = (c * counts for c in cmd)
        rate_des = [e + wk for e, wk in zip(row[_ERR], w, strict=True)]
        locked, crashed = bool(row[_ESTOP]), bool(row[_CRASHED])
        flying = any(c > 0.0 for c in cmd)
        ok = not (locked or crashed)
        info = (1 | 8) * ok + 2 + 4 + 16 * flying + 32 * crashed + 64 * locked + 128 * crashed
        deg = math.degrees
        return {
            "gyro.x": deg(w[0]), "gyro.y": deg(w[1]), "gyro.z": deg(w[2]),
            "acc.x": acc[0], "acc.y": acc[1], "acc.z": acc[2],
            "stabilizer.roll": deg(roll), "stabilizer.pitch": -deg(pitch),
            "stabilizer.yaw": deg(yaw), "stabilizer.thrust": row[_RATIO] * COUNTS_FULL_SCALE,
            "stateEstimate.x": p[0], "stateEstimate.y": p[1], "stateEstimate.z": p[2],
            "stateEstimate.vx": v[0], "stateEstimate.vy": v[1], "stateEstimate.vz": v[2],
            "stateEstimate.qx": qx, "stateEstimate.qy": qy, "stateEstimate.qz": qz,
            "stateEstimate.qw": qw, "stateEstimate.yaw": deg(yaw),
            "controller.cmd_thrust": (m1 + m2 + m3 + m4) / 4.0,
            "controller.cmd_roll": (m3 + m4 - m1 - m2) / 2.0,
            "controller.cmd_pitch": (m1 + m4 - m2 - m3) / 2.0,
            "controller.cmd_yaw": -(m1 + m3 - m2 - m4) / 4.0,
            "controller.rollRate": deg(rate_des[0]), "controller.pitchRate": -deg(rate_des[1]),
            "controller.yawRate": deg(rate_des[2]),
            "supervisor.info": float(info),
            "sys.canfly": float(ok), "sys.isFlying": float(flying), "sys.isTumbled": float(crashed),
            "pm.vbat": power.terminal_v,
            "pm.batteryLevel": round(100.0 * self.batteries[i].soc),
        }  # fmt: skip
