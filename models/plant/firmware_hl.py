"""The simulated firmware's high-level commander: a landing flown from the onboard estimate.

What it models of bitcraze/crazyflie-firmware (numpy side, on one vehicle's rows: H of
models.plant.layout for its own state, Z and U for the vehicle's):

- the onboard position estimate: the newest external pose (``extpos.send_extpose``, port 6,
  crtp_localization_service.c) advanced by the vehicle's velocity since (its IMU), while the
  Kalman estimator is selected (``stabilizer.estimator = 2``; the default complementary
  filter, estimator_complementary.c, drops position measurements; switching estimators
  resets the estimate). A vehicle without a pose since has no position estimate here (the
  firmware's would be a drift), and a land it receives is refused with an event: the ground
  must select the Kalman filter and feed poses for a hand-over to work;
- priority (commander.c, stabilizer.c): every legacy or generic setpoint is taken at CRTP
  priority and stops the planner (commanderSetSetpoint calls crtpCommanderHighLevelStop);
  ``send_notify_setpoint_stop`` relaxes the priority (commanderRelaxPriority), after which
  the high-level commander's setpoint wins at every run. A stopped planner's setpoint is the
  null setpoint: motors off (crtp_commander_high_level.c, GetSetpoint), so a notification that
  no plan follows cuts the motors. Before the first legacy setpoint (boot) the model keeps
  the high-level commander silent: its null setpoints there change nothing the plant models;
- ``land`` (command 8, struct data_land_2: group mask, height, yaw, useCurrentYaw, duration)
  and ``stop`` (command 3): planner.c plan_land, from the estimated position straight down
  to ``height`` over ``duration`` with the 7th-order rest-to-rest profile of
  piecewise_plan_7th_order_no_jerk (zero velocity, acceleration and jerk at both ends), yaw
  turning the shortest way to the commanded one (or kept: useCurrentYaw); a land while
  landing is refused (plan_land returns 1); when the landing's time is over the planner
  stops (plan_current_goal: LANDING -> IDLE), i.e. motors off on the floor. A command for a
  group mask other than 0 is ignored: the vehicles keep hlCommander.groupmask = 0 (isInGroup);
- the position controller at 100 Hz (RATE_HL_COMMANDER; stabilizer.c POSITION_RATE): the
  cascade of position_controller_pid.c (a P on position to a velocity setpoint beside the
  plan's, a PI on velocity) with the plan's acceleration fed forward, turned into a tilt
  (at most ``MAX_TILT_RAD``) and then body rates (roll and pitch as angles for an axis the
  ground left in angle mode: the firmware's position controller does not read
  flightmode.stabMode*), and a thrust for the firmware's own mass (CF_MASS of
  platform_defaults_cf2.h: 0.0325 kg for the thrust upgrade kit build, else 0.029 kg) in the
  build's thrust map: what the plant's mixer then flies.

Its gains are the firmware's defaults read as accelerations (a model choice: the firmware
adds thrust counts to a fixed base); they fly the landing the way the firmware does, which is
what the dry-run needs to show a hand-over. The estimate is the model's weak point: it is as
good as the poses the ground sends, advanced by the true velocity (no IMU drift).
"""

from __future__ import annotations

import math

import numpy as np

from models.plant.events import PlantEvent
from models.plant.firmware import hover_ratio
from models.plant.firmware_toc import KALMAN
from models.plant.layout import H, U, Z
from models.plant.settings import FirmwareSettings
from models.rotation import rotation_np
from models.state import QUAT, VEL

RATE_HZ = 100.0
"""The high-level commander and the position controller run at 100 Hz (RATE_HL_COMMANDER)."""
FIRMWARE_MASS_KG = {"thrust_upgrade_kit": 0.0325}
DEFAULT_MASS_KG = 0.029
GRAVITY_M_S2 = 9.81
GROUP_MASK = 0
"""hlCommander.groupmask of every simulated vehicle (the firmware's default)."""
# The cascade of position_controller_pid.c with the defaults of platform_defaults_cf2.h
# (PID_POS_*_KP = 2 1/s to a velocity setpoint; PID_VEL_Z_KP 25 and KI 15 thrust kilocounts
# per m/s and per m, PID_VEL_X_KP 25 deg of tilt per m/s), turned into accelerations for a
# 0.034 kg vehicle on the thrust upgrade kit's 0.18 N per motor: the model's gains.
KP_POS = np.array([2.0, 2.0, 2.0])  # velocity setpoint per metre [1/s]
KV = np.array([4.3, 4.3, 8.0])  # acceleration per m/s of velocity error [1/s]
KI_V = np.array([0.2, 0.2, 4.8])  # acceleration per metre of integrated velocity error [1/s^2]
INTEGRAL_LIMIT_M_S2 = np.array([1.0, 1.0, 3.0])  # of the integral's acceleration
MAX_VELOCITY_M_S = 1.0  # PID_POS_VEL_*_MAX
K_ATT = 8.0  # rad/s per rad of tilt error
K_YAW = 2.0  # rad/s per rad of yaw error
MAX_TILT_RAD = 0.3
MIN_DURATION_S = 0.1
_X, _ANGLE = Z["x"], Z["angle_mode"]
_Z_ESTOP = Z.index("estop")
_U_PACKET = slice(U["fresh"].start, U["ratio"].stop)  # fresh, rates (3), ratio
_RELAXED, _LANDING, _KALMAN = H.index("relaxed"), H.index("landing"), H.index("kalman")
_START, _END_Z, _T0 = H["start"], H.index("end_z"), H.index("t0")
_DURATION, _YAW0, _YAW1 = H.index("duration"), H.index("yaw0"), H.index("yaw1")
_INTEGRAL, _POSE, _POSE_T = H["integral"], H["pose"], H.index("pose_t")
_YAW_OFFSET = H.index("yaw_offset")


def rest_to_rest(tau: float) -> tuple[float, float, float]:
    """(s, ds/dtau, d2s/dtau2) of the 7th-order profile s = 35 t^4 - 84 t^5 + 70 t^6 - 20 t^7
    on tau in [0, 1] (held at the ends)."""
    t = min(max(tau, 0.0), 1.0)
    s = t**4 * (35.0 - 84.0 * t + 70.0 * t * t - 20.0 * t**3)
    ds = 140.0 * t**3 * (1.0 - t) ** 3
    dds = 420.0 * t * t * (1.0 - t) ** 2 * (1.0 - 2.0 * t)
    return s, ds, dds


def boot_row(h_row: np.ndarray, estimator: float, true_yaw_rad: float = 0.0) -> None:
    """A booted vehicle with this ``stabilizer.estimator``, standing at ``true_yaw_rad``: no
    external pose yet, planner stopped, CRTP priority; its yaw estimate starts at 0
    (kalman.initialYaw, 0 by default: the estimators count yaw from the heading at power-on)."""
    h_row[:] = 0.0
    h_row[_KALMAN] = 1.0 if int(estimator) == KALMAN else 0.0
    h_row[_POSE_T] = math.nan
    h_row[_YAW_OFFSET] = _wrap(-true_yaw_rad)


def yaw_estimate(h_row: np.ndarray, true_yaw_rad: float) -> float:
    """The onboard yaw estimate [rad] of a vehicle whose true yaw is ``true_yaw_rad``: the
    gyro-integrated yaw since power-on, or, once the Kalman filter has fused an external
    pose with an orientation, that pose's yaw carried on by the gyro (no drift modelled)."""
    return _wrap(true_yaw_rad + h_row[_YAW_OFFSET])


def yaw_of(q) -> float:
    """Yaw [rad] (ZYX) of an xyzw quaternion."""
    qx, qy, qz, qw = q
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class HighLevelCommander:
    """The high-level commanders of one plant's vehicles (their state is in the H rows)."""

    def __init__(self, settings: FirmwareSettings) -> None:
        self.settings = settings
        self.mass_kg = FIRMWARE_MASS_KG.get(settings.build, DEFAULT_MASS_KG)

    # --- packets --------------------------------------------------------------------------

    @staticmethod
    def pose(
        h_row: np.ndarray, position_m, t_s: float, quaternion_xyzw=None, true_yaw_rad=0.0
    ) -> None:
        """An external pose reached the estimator at plant time t_s [s] (only the Kalman
        filter uses it); with an orientation, the yaw estimate takes its yaw (the filter's
        convergence is not modelled)."""
        if h_row[_KALMAN]:
            h_row[_POSE] = position_m
            h_row[_POSE_T] = t_s
            if quaternion_xyzw is not None:
                h_row[_YAW_OFFSET] = _wrap(yaw_of(quaternion_xyzw) - true_yaw_rad)

    @staticmethod
    def select_estimator(h_row: np.ndarray, estimator: float, true_yaw_rad: float = 0.0) -> None:
        """A write of ``stabilizer.estimator``: the new estimator starts without a pose, its
        yaw from 0 (estimatorKalmanInit: kalman.initialYaw)."""
        kalman = 1.0 if int(estimator) == KALMAN else 0.0
        if kalman != h_row[_KALMAN]:
            h_row[_KALMAN], h_row[_POSE_T] = kalman, math.nan
            h_row[_YAW_OFFSET] = _wrap(-true_yaw_rad)

    @staticmethod
    def notify_setpoint_stop(h_row: np.ndarray) -> None:
        """commanderRelaxPriority: the high-level commander's setpoints win from now on."""
        h_row[_RELAXED] = 1.0

    @staticmethod
    def low_level_setpoint(h_row: np.ndarray) -> None:
        """A setpoint at CRTP priority: it outranks the high-level commander and stops it."""
        h_row[_RELAXED] = 0.0
        h_row[_LANDING] = 0.0

    @staticmethod
    def stop(name: str, h_row: np.ndarray, group_mask: int, t_s: float) -> list[PlantEvent]:
        """Command 3: stop the planner (with priority relaxed: motors off)."""
        if not _in_group(group_mask):
            return [_ignored(t_s, name, "stop", group_mask)]
        h_row[_LANDING] = 0.0
        return []

    def land(self, name: str, h_row, z_row, got, t_s: float) -> list[PlantEvent]:
        """Command 8 (``got``: a firmware_wire.HighLevelLand) at plant time t_s [s]."""
        if not _in_group(got.group_mask):
            return [_ignored(t_s, name, "land", got.group_mask)]
        if z_row[_Z_ESTOP]:
            return []
        start = estimate(h_row, z_row, t_s)
        if start is None:
            why = (
                "no external pose received" if h_row[_KALMAN]
                else "stabilizer.estimator is not the Kalman filter (2), the one that fuses poses"
            )  # fmt: skip
            why = f"high-level land refused: no position estimate ({why})"
            return [PlantEvent(t_s, name, "high_level_refused", why)]
        if h_row[_LANDING]:
            why = "high-level land refused: already landing (plan_land)"
            return [PlantEvent(t_s, name, "high_level_refused", why)]
        yaw0 = yaw_of(z_row[_X][QUAT])
        yaw1 = yaw0 if got.use_current_yaw else yaw0 + _wrap(got.yaw_rad - yaw0)
        h_row[_START] = start
        h_row[_END_Z] = got.height_m
        h_row[_T0] = t_s
        h_row[_DURATION] = max(got.duration_s, MIN_DURATION_S)
        h_row[_YAW0], h_row[_YAW1] = yaw0, yaw1
        h_row[_INTEGRAL] = 0.0
        h_row[_LANDING] = 1.0
        detail = (
            f"high-level land from {start[2]:.2f} m to {got.height_m:.2f} m in {got.duration_s:g} s"
        )
        if not h_row[_RELAXED]:
            detail += ": low-level setpoints keep priority (no notify first), it does not fly"
        return [PlantEvent(t_s, name, "high_level_land", detail)]

    # --- the 100 Hz run ---------------------------------------------------------------------

    def tick(self, name: str, h_row, z_row, u_row, t_s: float, period_s: float) -> list[PlantEvent]:
        """One run of the commander at plant time t_s [s] (every ``period_s``): with priority
        relaxed, a fresh setpoint into ``u_row`` (the landing's, or motors off)."""
        if not h_row[_RELAXED] or z_row[_Z_ESTOP]:
            return []
        if not h_row[_LANDING]:
            u_row[_U_PACKET] = (1.0, 0.0, 0.0, 0.0, 0.0)  # the stopped planner's null setpoint
            return []
        t0, duration = h_row[_T0], h_row[_DURATION]
        tau = (t_s - t0) / duration
        self._fly(h_row, z_row, u_row, tau, duration, period_s, t_s)
        if tau >= 1.0:
            h_row[_LANDING] = 0.0
            detail = f"high-level landing over after {t_s - t0:.2f} s: planner stopped, motors off"
            return [PlantEvent(t_s, name, "high_level_stop", detail)]
        return []

    def _fly(self, h_row, z_row, u_row, tau, duration, period_s, t_s) -> None:
        start = h_row[_START]
        delta = np.array([0.0, 0.0, h_row[_END_Z] - start[2]])
        s, ds, dds = rest_to_rest(tau)
        p_ref = start + s * delta
        v_ref = ds / duration * delta
        a_ref = dds / duration**2 * delta
        yaw0, yaw1 = h_row[_YAW0], h_row[_YAW1]
        yaw_ref, yaw_rate_ff = yaw0 + s * (yaw1 - yaw0), ds / duration * (yaw1 - yaw0)
        p, vel = estimate(h_row, z_row, t_s), z_row[_X][VEL]
        v_cmd = v_ref + np.clip(KP_POS * (p_ref - p), -MAX_VELOCITY_M_S, MAX_VELOCITY_M_S)
        limit = INTEGRAL_LIMIT_M_S2 / KI_V
        h_row[_INTEGRAL] = np.clip(h_row[_INTEGRAL] + (v_cmd - vel) * period_s, -limit, limit)
        acc = a_ref + KV * (v_cmd - vel) + KI_V * h_row[_INTEGRAL]
        acc[2] = max(acc[2] + GRAVITY_M_S2, 0.2 * GRAVITY_M_S2)
        horizontal, limit = math.hypot(acc[0], acc[1]), acc[2] * math.tan(MAX_TILT_RAD)
        if horizontal > limit:
            acc[:2] *= limit / horizontal
        r = rotation_np(np.asarray(z_row[_X][QUAT], dtype=float))
        p_cmd, q_cmd = self._tilt(r, acc / np.linalg.norm(acc), yaw_ref, z_row[_ANGLE])
        yaw_err = _wrap(yaw_ref - math.atan2(r[1, 0], r[0, 0]))
        thrust_n = max(self.mass_kg * float(acc @ r[:, 2]), 0.0)
        ratio = hover_ratio(thrust_n / 4.0, self.settings)
        u_row[_U_PACKET] = (1.0, p_cmd, q_cmd, K_YAW * yaw_err + yaw_rate_ff, ratio)

    @staticmethod
    def _tilt(r: np.ndarray, b3_des: np.ndarray, yaw_ref: float, angle_mode) -> tuple:
        """Roll and pitch commands towards the body z axis ``b3_des`` at ``yaw_ref``: body
        rates [rad/s], or ZYX angles [rad] on the axes in angle mode."""
        c, s = math.cos(yaw_ref), math.sin(yaw_ref)
        bx = c * b3_des[0] + s * b3_des[1]  # b3_des in the yaw-rotated frame: (s_th c_ph,
        by = -s * b3_des[0] + c * b3_des[1]  # -s_ph, c_th c_ph) for R = Rz Ry Rx
        roll_des = math.atan2(-by, math.hypot(bx, b3_des[2]))
        pitch_des = math.atan2(bx, b3_des[2])
        err = r.T @ np.cross(r[:, 2], b3_des)  # body-frame tilt error
        rates = (K_ATT * float(err[0]), K_ATT * float(err[1]))
        return (
            roll_des if angle_mode[0] else rates[0],
            pitch_des if angle_mode[1] else rates[1],
        )


def estimate(h_row: np.ndarray, z_row: np.ndarray, t_s: float) -> np.ndarray | None:
    """The onboard position estimate [m, world] at t_s [s] (None: no external pose yet)."""
    if math.isnan(h_row[_POSE_T]):
        return None
    return h_row[_POSE] + z_row[_X][VEL] * max(t_s - h_row[_POSE_T], 0.0)


def _in_group(group_mask: int) -> bool:
    return group_mask == 0 or (group_mask & GROUP_MASK) != 0


def _ignored(t_s: float, name: str, what: str, group_mask: int) -> PlantEvent:
    detail = f"high-level {what} for group mask {group_mask:#04x} ignored (groupmask 0)"
    return PlantEvent(t_s, name, "high_level_refused", detail)
