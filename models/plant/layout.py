"""Row layouts of the plant's per-vehicle arrays: one place for every index into them.

The compiled step works on three arrays with one row per vehicle (numpy shape (N, width)):

- the vehicle state Z: the 13-state rigid body (models.state order), the four motor thrusts,
  and the firmware's internal state;
- the input U written by the plant between steps: the latest received setpoint and the
  interaction wrench of user models (world frame); a scalar ``tick`` input (1 on steps where
  the onboard controller runs) goes beside it;
- the aerodynamic output A of the compiled interaction models: force, torque (world frame)
  and the distance to the nearest other vehicle;
- the onboard high-level commander's state H (models.plant.firmware_hl), numpy side only.
"""

from __future__ import annotations


class Layout:
    """Named contiguous column slices of a row vector."""

    def __init__(self, *fields: tuple[str, int]) -> None:
        start = 0
        self.slices: dict[str, slice] = {}
        for name, size in fields:
            self.slices[name] = slice(start, start + size)
            start += size
        self.width = start

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def index(self, name: str) -> int:
        """Column of a one-element field."""
        s = self.slices[name]
        if s.stop - s.start != 1:
            raise KeyError(f"{name} has {s.stop - s.start} columns")
        return s.start


Z = Layout(
    ("x", 13),  # [p, v, q (xyzw), w] world position/velocity, body rates
    ("motor_n", 4),  # actual rotor thrusts [N], M1..M4
    ("motor_cmd", 4),  # commanded rotor thrusts [N], held between controller ticks
    ("rate_int", 3),  # rate-loop error integrals [rad]
    ("rate_err", 3),  # previous rate errors [rad/s]
    ("att_int", 3),  # attitude-loop error integrals [rad s]
    ("att_err", 3),  # previous attitude errors [rad]
    ("yaw_des", 1),  # integrated yaw-angle setpoint [rad]
    ("sp_rates", 3),  # latched body-rate setpoint [rad/s]
    ("sp_ratio", 1),  # latched thrust command ratio counts / 65535 (after the firmware clamp)
    ("age", 1),  # time since the last accepted setpoint [s]
    ("locked", 1),  # 1 while thrust is locked (boot, after the watchdog stop)
    ("crashed", 1),  # 1 after a tumble cut: motors stay off
    ("tilt_t", 1),  # time tilted beyond the tumble angle [s]
    ("upside_t", 1),  # time upside down [s]
    ("mode", 1),  # 0 motors off, 1 flying its setpoint, 2 levelling (watchdog), 3 locked
    ("contact", 1),  # 1 while resting on the floor
    ("impact", 1),  # downward speed when the floor stopped the body this step [m/s]
    ("event", 1),  # 1 on a step where a mode, contact or crash flag changed
    ("angle_mode", 2),  # roll, pitch: 1 while flightmode.stabModeRoll/Pitch = ANGLE (boot)
    ("estop", 1),  # 1 after an emergency stop: supervisor locked, reboot required
    ("es_wd", 1),  # time since the last emergency-stop watchdog notification [s]; < 0: never
    ("soc", 1),  # battery state of charge, 0..1 (models.plant.battery_sag; 1 when not modelled)
)

U = Layout(
    ("fresh", 1),  # 1 on the step a setpoint arrives
    ("rates", 3),  # its body-rate setpoint [rad/s]
    ("ratio", 1),  # its thrust ratio after the firmware clamp
    ("lock_warned", 1),  # 1 once a thrust_locked event was reported (until unlocked)
    ("force", 3),  # user interaction force [N], world
    ("torque", 3),  # user interaction torque [N m], world
)

A = Layout(
    ("force", 3),  # compiled interaction force [N], world
    ("torque", 3),  # compiled interaction torque [N m], world
    ("nearest", 1),  # distance to the nearest other vehicle's centre [m]
    ("gyro", 3),  # gyro measurement error the rate loop sees [rad/s], body (onboard_noise)
)

H = Layout(
    ("relaxed", 1),  # 1 after a setpoint-stop notification: high-level setpoints win
    ("kalman", 1),  # 1 while stabilizer.estimator = 2: the estimator fuses external poses
    ("landing", 1),  # 1 while the planner flies a landing (TRAJECTORY_STATE_LANDING)
    ("start", 3),  # where the landing starts [m, world]
    ("end_z", 1),  # the height it ends at [m]
    ("t0", 1),  # plant time it started [s]
    ("duration", 1),  # [s]
    ("yaw0", 1),  # yaw at its start [rad]
    ("yaw1", 1),  # yaw at its end [rad]
    ("integral", 3),  # the position controller's velocity-error integrals [m, world]
    ("pose", 3),  # the newest external position [m, world]
    ("pose_t", 1),  # plant time it arrived [s]; nan: none yet
    ("yaw_offset", 1),  # the onboard yaw estimate minus the true yaw [rad]
)

GUST_CHANNELS = 3  # per ordered pair: axial factor, lateral x, lateral y (unit variance);
# the pair (i, i) carries vehicle i's ambient air (x, y, z), models.plant.onboard_noise

MODE_OFF, MODE_RATE, MODE_LEVEL, MODE_LOCKED = 0.0, 1.0, 2.0, 3.0
