"""The parameter and log tables of the simulated Crazyflie firmware (its TOCs).

A subset of the real firmware's tables, names and C types as the firmware declares them
(PARAM_ADD / LOG_ADD in bitcraze/crazyflie-firmware): ``flightmode.*``
(crtp_commander_rpyt.c), ``stabilizer.controller`` / ``.estimator`` (stabilizer.c),
``stabilizer.stop`` (supervisor.c), ``pid_rate.*`` / ``pid_attitude.*`` defaults
(platform_defaults_cf2.h), ``locSrv.*`` (crtp_localization_service.c), ``crtpsrv.echoDelay``
(crtpservice.c), ``powerDist.idleThrust`` (power_distribution_quadrotor.c). The type codes
are the firmware's (param.h, log.h). Ids are the positions in the tables: the emulated
firmware answers its TOC with these ids and the plant decodes parameter writes with them.

Units of the log variables: ``gyro.*`` deg/s (body frame), ``acc.*`` g (body frame),
``stabilizer.roll/pitch/yaw`` deg (pitch in the firmware's legacy sign: nose up positive),
``stateEstimate.x/y/z`` m (world), ``controller.*Rate`` deg/s (the rate setpoint in the
firmware's axes: pitch legacy), ``controller.cmd_*`` the PID outputs (counts), ``pm.vbat`` V.
"""

from __future__ import annotations

from dataclasses import dataclass

PARAM_TYPES: dict[str, int] = {
    "uint8_t": 0x08,
    "uint16_t": 0x09,
    "uint32_t": 0x0A,
    "int8_t": 0x00,
    "int16_t": 0x01,
    "int32_t": 0x02,
    "float": 0x06,
}
"""param.h type codes (low nibble of the TOC metadata byte)."""
PARAM_READ_ONLY = 0x40
"""param.h: metadata bit of a read-only parameter."""
LOG_TYPES: dict[str, int] = {
    "uint8_t": 1,
    "uint16_t": 2,
    "uint32_t": 3,
    "int8_t": 4,
    "int16_t": 5,
    "int32_t": 6,
    "float": 7,
    "FP16": 8,
}
"""log.h type codes."""
STRUCT_OF: dict[str, str] = {
    "uint8_t": "<B",
    "uint16_t": "<H",
    "uint32_t": "<L",
    "int8_t": "<b",
    "int16_t": "<h",
    "int32_t": "<i",
    "float": "<f",
    "FP16": "<e",
}


@dataclass(frozen=True)
class Variable:
    """One TOC entry: ``group.name``, its C type, default value, read-only flag."""

    group: str
    name: str
    ctype: str
    default: float = 0.0
    read_only: bool = False

    @property
    def full_name(self) -> str:
        return f"{self.group}.{self.name}"

    @property
    def struct(self) -> str:
        return STRUCT_OF[self.ctype]


def _group(group: str, ctype: str, names: str, default: float = 0.0, ro: bool = False):
    return [Variable(group, n, ctype, default, ro) for n in names.split()]


def _gains(group: str, values: dict[str, float]) -> list[Variable]:
    return [Variable(group, k, "float", v) for k, v in values.items()]


PARAMS: tuple[Variable, ...] = (
    *_group("stabilizer", "uint8_t", "estimator controller stop"),
    Variable("flightmode", "althold", "uint8_t"),
    Variable("flightmode", "poshold", "uint8_t"),
    Variable("flightmode", "posSet", "uint8_t"),
    Variable("flightmode", "yawMode", "uint8_t", 2.0),
    Variable("flightmode", "yawRst", "uint8_t"),
    Variable("flightmode", "stabModeRoll", "uint8_t", 1.0),  # ANGLE at boot
    Variable("flightmode", "stabModePitch", "uint8_t", 1.0),  # ANGLE at boot
    Variable("flightmode", "stabModeYaw", "uint8_t", 0.0),  # RATE at boot
    Variable("commander", "enHighLevel", "uint8_t", 1.0),
    Variable("supervisor", "tmblChckEn", "uint8_t", 1.0),
    Variable("powerDist", "idleThrust", "uint32_t"),
    *_gains(
        "pid_rate",
        {
            "roll_kp": 250.0,
            "roll_ki": 500.0,
            "roll_kd": 2.5,
            "pitch_kp": 250.0,
            "pitch_ki": 500.0,
            "pitch_kd": 2.5,
            "yaw_kp": 120.0,
            "yaw_ki": 16.7,
            "yaw_kd": 0.0,
        },
    ),
    *_gains(
        "pid_attitude",
        {
            "roll_kp": 6.0,
            "roll_ki": 3.0,
            "roll_kd": 0.0,
            "pitch_kp": 6.0,
            "pitch_ki": 3.0,
            "pitch_kd": 0.0,
            "yaw_kp": 6.0,
            "yaw_ki": 1.0,
            "yaw_kd": 0.35,
        },
    ),
    Variable("locSrv", "extPosStdDev", "float", 0.01),
    Variable("locSrv", "extQuatStdDev", "float", 4.5e-3),
    Variable("crtpsrv", "echoDelay", "uint16_t"),
    Variable("kalman", "resetEstimation", "uint8_t"),
    *_group("motorPowerSet", "uint8_t", "enable"),
    *_group("motorPowerSet", "uint16_t", "m1 m2 m3 m4"),
    Variable("firmware", "revision0", "uint32_t", 0.0, True),
    Variable("firmware", "revision1", "uint16_t", 0.0, True),
    Variable("firmware", "modified", "uint8_t", 0.0, True),
    Variable("cpu", "flash", "uint16_t", 1024.0, True),
)

LOGS: tuple[Variable, ...] = (
    *_group("pm", "float", "vbat"),
    *_group("pm", "int8_t", "state"),
    *_group("pm", "uint8_t", "batteryLevel"),
    *_group("gyro", "float", "x y z"),
    *_group("acc", "float", "x y z"),
    *_group("stabilizer", "float", "roll pitch yaw thrust"),
    *_group("stateEstimate", "float", "x y z vx vy vz qx qy qz qw yaw"),
    *_group("controller", "float", "cmd_thrust cmd_roll cmd_pitch cmd_yaw"),
    *_group("controller", "float", "rollRate pitchRate yawRate"),
    *_group("supervisor", "uint16_t", "info"),
    *_group("sys", "uint8_t", "canfly isFlying isTumbled"),
    *_group("radio", "uint8_t", "rssi"),
    *_group("ext_pos", "float", "X Y Z"),
)

PARAM_ID: dict[str, int] = {v.full_name: i for i, v in enumerate(PARAMS)}
LOG_ID: dict[str, int] = {v.full_name: i for i, v in enumerate(LOGS)}

RATE, ANGLE = 0, 1
"""crtp_commander_rpyt.c RPYType: the values of ``flightmode.stabMode*``."""
KALMAN = 2
"""estimator.h StateEstimatorType: ``stabilizer.estimator`` of the Kalman filter (0 is any:
the complementary filter unless a deck asks for the Kalman one)."""


def boot_params() -> dict[str, float]:
    """Every parameter's value at boot (the firmware's defaults)."""
    return {v.full_name: v.default for v in PARAMS}


def rate_mode_params() -> dict[str, float]:
    """The boot values with roll and pitch in rate mode, the PID controller and the Kalman
    estimator selected: what a ground station writes before flying body rates
    (stabilizer.controller = 1, PID; stabilizer.estimator = 2, KALMAN)."""
    out = boot_params()
    out.update({"flightmode.stabModeRoll": RATE, "flightmode.stabModePitch": RATE})
    out["stabilizer.controller"] = 1.0
    out["stabilizer.estimator"] = float(KALMAN)
    return out
