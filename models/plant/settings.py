"""Typed plant settings (the ``[plant]`` table of the config). Owned by the plant package.

Every field has a default, so ``PlantSettings()`` is the documented simulated lab. Rates in Hz,
times in s, lengths in m, noise as standard deviations. Sources of the defaults are in
docs/models.md ("Plant").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from models.plant.uncertainty import UncertaintySettings
from models.schema import bounded


@dataclass(frozen=True)
class RateControllerSettings:
    """Onboard PID (firmware controller_pid) at ``rate_hz``, gains normalised by inertia.

    Rate loop per body axis: torque = J (kp e + ki integral(e) + kd de/dt), e = rate setpoint -
    gyro [rad/s], derivative of the error as in the firmware, integral clamped to
    ``integral_limit_rad``. Attitude loop (yaw always, roll and pitch only when the watchdog
    levels the vehicle): rate setpoint = kp e + ki integral(e) + kd de/dt on the angle error.
    Defaults: the firmware's rate gains (250, 500, 2.5 counts per deg/s on roll and pitch;
    120, 16.7, 0 on yaw) converted with the upgrade kit's 0.18 N per motor, with kd raised
    from 1.8 to 3.0 to damp the 0.05 s motor lag (10-90 % rise time of a rate step ~30 ms).
    """

    rate_hz: float = bounded(500.0, ge=50.0, le=2000.0)
    kp_1_s: tuple[float, ...] = bounded((180.0, 180.0, 15.4), ge=0.0, length=3)
    ki_1_s2: tuple[float, ...] = bounded((360.0, 360.0, 2.1), ge=0.0, length=3)
    kd: tuple[float, ...] = bounded((3.0, 3.0, 0.0), ge=0.0, length=3)
    integral_limit_rad: tuple[float, ...] = bounded((0.58, 0.58, 2.91), ge=0.0, length=3)
    attitude_kp_1_s: tuple[float, ...] = bounded((6.0, 6.0, 6.0), ge=0.0, length=3)
    attitude_ki_1_s2: tuple[float, ...] = bounded((3.0, 3.0, 1.0), ge=0.0, length=3)
    attitude_kd: tuple[float, ...] = bounded((0.0, 0.0, 0.35), ge=0.0, length=3)
    attitude_integral_limit_rad: tuple[float, ...] = bounded((0.35, 0.35, 6.28), ge=0.0, length=3)


FirmwareBuild = Literal["cf21_plus", "thrust_upgrade_kit", "legacy_propellers"]

FIRMWARE_THRUST_N: dict[str, tuple[float, float]] = {
    "cf21_plus": (0.12, 0.012817578393224994),
    "thrust_upgrade_kit": (0.18, 0.01922636758983749),
    "legacy_propellers": (0.12, 0.012817578393224994),
}
"""Per-motor (THRUST_MAX, THRUST_MIN) [N] of each crazyflie-firmware cf2 build, from
src/platform/interface/platform_defaults_cf2.h (the CONFIG_ENABLE_THRUST_BAT_COMPENSATED
branch): CONFIG_CRAZYFLIE_21_PLUS (the default, 2.1+ propellers),
CONFIG_CRAZYFLIE_THRUST_UPGRADE_KIT, CONFIG_CRAZYFLIE_LEGACY_PROPELLERS."""


@dataclass(frozen=True)
class FirmwareSettings:
    """The simulated Crazyflie's firmware: its build, command semantics and identity.

    Sources (bitcraze/crazyflie-firmware): the thrust constants of ``build`` are
    platform_defaults_cf2.h (:data:`FIRMWARE_THRUST_N`): one thrust count is THRUST_MAX /
    65535 N per motor when the build compensates battery voltage (motors.c,
    motorsCompensateBatteryVoltage), and a motor asked for less than THRUST_MIN gets ratio 0
    (it does not spin). The commander watchdog (level after 0.5 s, motors off after 2 s) and
    the emergency-stop watchdog (1 s after the last notification, once one was received)
    are supervisor.c (COMMANDER_WDT_TIMEOUT_STABILIZE / _SHUTDOWN,
    DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT). ``crtp_protocol_version``, ``release`` and
    ``device_type`` are what platformservice.c answers (PROTOCOL_VERSION, V_STAG, the device
    type name); cflib takes the emergency stop to the supervisor port from protocol 12 on.
    The battery (models.plant.battery): ``battery_v`` is its open-circuit voltage at boot
    (its state of charge on the firmware's charge curve), ``battery_capacity_ah`` and
    ``battery_resistance_ohm`` its charge and power-path resistance; ``pm.vbat`` logs the
    terminal voltage under the rotors' load, which sags with thrust and with discharge.
    """

    build: FirmwareBuild = bounded("thrust_upgrade_kit", doc="cf2 build: thrust constants")
    battery_compensated: bool = bounded(True, doc="CONFIG_ENABLE_THRUST_BAT_COMPENSATED")
    watchdog_level_s: float = bounded(0.5, gt=0.0, doc="no setpoint this long: level")
    watchdog_off_s: float = bounded(2.0, gt=0.0, doc="no setpoint this long: motors off")
    emergency_stop_watchdog_s: float = bounded(
        1.0, gt=0.0, doc="emergency stop this long after the last watchdog notification"
    )
    max_rate_setpoint_deg_s: float = bounded(2000.0, gt=0.0, doc="larger rates are rejected")
    tumble_tilt_deg: float = bounded(60.0, gt=0.0, le=180.0)
    tumble_tilt_s: float = bounded(1.0, ge=0.0)
    upside_down_s: float = bounded(0.1, ge=0.0)
    crtp_protocol_version: int = bounded(12, ge=4, le=255, doc="platformservice answer")
    release: str = bounded("2026.04", doc="firmware version string (V_STAG)")
    device_type: str = bounded("Crazyflie 2.1", doc="device type name")
    # a freshly charged pack (charge end 4.20 V): the tight I-stack's bottom vehicle, at 1.6 x
    # its hover thrust, reaches the critical 3.7 V in about 60 s from 3.9 V (half charged)
    battery_v: float = bounded(4.15, ge=3.0, le=4.2, doc="open-circuit voltage at boot, V")
    battery_capacity_ah: float = bounded(0.25, gt=0.0, doc="battery charge, Ah")
    battery_resistance_ohm: float = bounded(0.10, ge=0.0, doc="power path resistance, ohm")
    rate_controller: RateControllerSettings = field(default_factory=RateControllerSettings)

    @property
    def thrust_max_per_motor_n(self) -> float:
        """THRUST_MAX of the build [N per motor]: 65535 thrust counts."""
        return FIRMWARE_THRUST_N[self.build][0]

    @property
    def thrust_min_per_motor_n(self) -> float:
        """THRUST_MIN of the build [N per motor]: a motor asked for less does not spin."""
        return FIRMWARE_THRUST_N[self.build][1]


@dataclass(frozen=True)
class MotorSettings:
    """Motors: first-order lag on each rotor's thrust. None keeps the vehicle parameter."""

    time_constant_s: float | None = bounded(None, ge=0.0, le=1.0)


@dataclass(frozen=True)
class BodyDragSettings:
    """Linear rotor/body drag in the body frame, F = -diag(c) R^T v [N per m/s]."""

    linear_n_per_m_s: tuple[float, ...] = bounded((0.007, 0.007, 0.008), ge=0.0, length=3)


@dataclass(frozen=True)
class DownwashSettings:
    """Truth downwash: models.downwash physics with one constant set.

    ``scale_with_thrust`` scales the source's jet speed by sqrt(min(T / (m g), 1)) (momentum
    theory), so that a vehicle with its motors off blows nothing; at and above hover it is the
    published model (the cap keeps a stack's momentum from being counted twice: a centre
    vehicle thrusting more than its weight re-accelerates the top vehicle's jet).
    ``model`` names the family: "dw" (the DW model, the controllers' own family, with the
    ``downwash_set`` constants) or "delayed_wake" (a Gaussian round jet with a transport
    delay, ``[plant.wake]``, models.plant.wake).
    """

    enabled: bool = True
    scale_with_thrust: bool = True
    model: Literal["dw", "delayed_wake"] = bounded("dw", doc="truth family (models.plant.wake)")


@dataclass(frozen=True)
class WakeSettings:
    """Constants of the delayed Gaussian wake (models.plant.wake; lengths m, speeds m/s)."""

    decay_constant: float = bounded(5.8, gt=0.0, doc="B of the round jet's centreline decay")
    source_diameter_m: float = bounded(0.092, gt=0.0, doc="equal-area disc of the 4 rotors")
    spreading_rate: float = bounded(0.094, gt=0.0, doc="S: dr_half / dz")
    drag_coefficient: float = bounded(1.17, ge=0.0)
    transport_delay: bool = True
    max_delay_s: float = bounded(0.5, ge=0.0, le=5.0)
    axial_blend_m: float = bounded(0.02, gt=0.0)
    range_m: float = bounded(1.0, gt=0.0)
    range_blend_m: float = bounded(0.1, gt=0.0)


@dataclass(frozen=True)
class DescentInflowSettings:
    """Thrust lost by rotors descending into their own wake (models.plant.rotor_aero).

    loss = ``max_loss`` exp(-((mu - ``peak_ratio``) / ``width_ratio``)^2) of the collective
    thrust, mu = descent speed along the body z axis over the induced velocity
    v_i = sqrt(T / (2 rho A_rotors)).
    """

    enabled: bool = False
    max_loss: float = bounded(0.25, ge=0.0, le=0.9)
    peak_ratio: float = bounded(0.8, gt=0.0, le=3.0)
    width_ratio: float = bounded(0.35, gt=0.0, le=3.0)


@dataclass(frozen=True)
class RotorDragSettings:
    """Rotor (blade-flapping and induced) drag that grows with rotor speed (rotor_aero).

    F = -sqrt(T / (m g)) R diag(``at_hover_n_per_m_s``) R^T v: proportional to the summed rotor
    speed, which goes as sqrt(thrust). With it on, ``body_drag`` is the airframe's alone.
    """

    enabled: bool = False
    at_hover_n_per_m_s: tuple[float, ...] = bounded((0.0070, 0.0070, 0.0078), ge=0.0, length=3)


@dataclass(frozen=True)
class BatterySagSettings:
    """The rotors' thrust as the battery sags over a flight (models.plant.battery_sag).

    The cell (models.plant.battery, its Crazyflie 2.1 defaults) starts at ``initial_soc`` and
    is drained by the rotors' power. With the build's battery compensation a motor reaches
    THRUST_MAX only while the loaded terminal voltage V is at least ``full_thrust_voltage_v``
    (above: capped at THRUST_MAX (V / full)^2); without it, thrust is the PWM curve's times
    (V / ``reference_voltage_v``)^2.
    """

    enabled: bool = False
    initial_soc: float = bounded(0.8, ge=0.0, le=1.0)
    full_thrust_voltage_v: float = bounded(3.6, gt=0.0, le=5.0)
    reference_voltage_v: float = bounded(3.9, gt=0.0, le=5.0)


@dataclass(frozen=True)
class ImuSettings:
    """Onboard gyro noise and motor vibration in the rate loop's measurement (onboard_noise).

    The rate PID sees w + e, e white at the aero rate with standard deviation
    sqrt(gyro_noise^2 + (vibration_at_hover (T / m g))^2) per axis [rad/s].
    """

    enabled: bool = False
    gyro_noise_rad_s: float = bounded(0.004, ge=0.0, le=1.0)
    vibration_at_hover_rad_s: float = bounded(0.05, ge=0.0, le=2.0)


@dataclass(frozen=True)
class AmbientSettings:
    """Room air: a force on each vehicle alone, per world axis an Ornstein-Uhlenbeck process
    of standard deviation ``force_n`` and correlation time ``correlation_time_s``."""

    enabled: bool = False
    force_n: float = bounded(0.002, ge=0.0, le=1.0)
    correlation_time_s: float = bounded(1.0, gt=0.0, le=100.0)


@dataclass(frozen=True)
class TurbulenceSettings:
    """Ornstein-Uhlenbeck fluctuation of every pair's interaction force (seeded).

    The pair force F becomes F (1 + intensity a) + lateral_intensity |F| (lx, ly, 0) with a,
    lx, ly unit-variance OU processes of correlation time ``correlation_time_s``.
    """

    enabled: bool = True
    intensity: float = bounded(0.25, ge=0.0, le=2.0)
    lateral_intensity: float = bounded(0.1, ge=0.0, le=2.0)
    correlation_time_s: float = bounded(0.05, gt=0.0, le=10.0)


@dataclass(frozen=True)
class BelowInteractionSettings:
    """The intake of a vehicle below sucks air down through the rotors of the one above.

    Potential-flow inflow of an actuator disc of radius ``intake_radius_m`` on its axis,
    w = v_i (1 - d / sqrt(d^2 + R^2)), v_i = sqrt(T_low / (2 rho A_rotors)); the upper
    rotors lose thrust dT = T_up w / ``pitch_speed_m_s`` (static propeller thrust falls about
    linearly with axial inflow) and its body feels the drag of that inflow. The mean force is
    modulated by the pair turbulence with ``turbulence_intensity`` (extra unsteadiness).
    """

    enabled: bool = True
    intake_radius_m: float = bounded(0.046, gt=0.0, le=1.0)
    pitch_speed_m_s: float = bounded(6.0, gt=0.0)
    drag_coefficient: float = bounded(1.3, ge=0.0)
    axial_blend_m: float = bounded(0.02, gt=0.0)
    range_m: float = bounded(1.0, gt=0.0)
    turbulence_intensity: float = bounded(1.0, ge=0.0, le=5.0)
    lateral_turbulence_intensity: float = bounded(0.3, ge=0.0, le=5.0)


@dataclass(frozen=True)
class GroundEffectSettings:
    """Cheeseman-Bennett ground effect T_ge = T / (1 - (R / 4 h)^2), capped at ``max_gain``.

    h = p_z - floor + ``rotor_height_m`` is the rotor plane's height above the floor.
    """

    enabled: bool = True
    rotor_height_m: float = bounded(0.02, gt=0.0, le=0.5)
    max_gain: float = bounded(1.3, ge=1.0, le=3.0)


@dataclass(frozen=True)
class FloorSettings:
    """The floor at z = ``height_m``: bodies stop on it, level, and do not slide."""

    enabled: bool = True
    height_m: float = 0.0


@dataclass(frozen=True)
class EventSettings:
    """Thresholds of the reported events."""

    collision_distance_m: float = bounded(0.05, gt=0.0, doc="centres closer: collision")
    hard_landing_m_s: float = bounded(
        0.5, ge=0.0, doc="floor impacts at least this fast are below_floor, slower touchdown"
    )


@dataclass(frozen=True)
class MocapSettings:
    """Motion capture: frame rate, noise (standard deviations), latency and occlusion; the
    vehicles named in ``misaligned`` are reported with their attitude turned by 90 deg about
    their body z (a rigid body whose x axis is the Crazyflie's left, not its forward)."""

    rate_hz: float = bounded(120.0, gt=0.0, le=2000.0)
    position_noise_m: float = bounded(0.0002, ge=0.0)
    attitude_noise_rad: float = bounded(0.001, ge=0.0)
    latency_s: float = bounded(0.008, ge=0.0, le=1.0)
    dropout_probability: float = bounded(0.0, ge=0.0, le=1.0)
    velocity_cutoff_hz: float = bounded(20.0, gt=0.0, doc="ground-side velocity filter")
    misaligned: tuple[str, ...] = bounded(
        (),
        doc="vehicles whose rigid body is defined with its x axis 90 deg (about body z) "
        "off the Crazyflie's forward: the dry-run of a wrongly defined body",
    )


@dataclass(frozen=True)
class RadioSettings:
    """Command link: delay = latency + jitter |n| (n standard normal), FIFO, seeded loss.
    The vehicles named in ``switched_off`` never answer their radio (the fake dongle has
    nobody at their URI): the dry-run of a vehicle that is off or behind a wrong URI."""

    latency_s: float = bounded(0.004, ge=0.0, le=1.0)
    jitter_s: float = bounded(0.001, ge=0.0, le=1.0)
    loss_probability: float = bounded(0.01, ge=0.0, le=1.0)
    switched_off: tuple[str, ...] = bounded(
        (), doc="vehicles whose radio does not answer (off, or not at the URI configured)"
    )


@dataclass(frozen=True)
class PlantSettings:
    """Simulated-world settings. Rates in Hz, times in s, noise as standard deviations.

    ``aero_rate_hz`` is how often the interaction forces are evaluated (held in between);
    physics_rate_hz must be a multiple of it and of the firmware's controller rate.
    ``backend`` "vm" evaluates the compiled step in casadi's virtual machine, "jit" compiles
    it to C with the system compiler (cached by source hash; about 10x faster stepping, seconds
    at the first construction of a configuration), "auto" picks "jit" when a compiler exists.
    ``uncertainty`` draws the true mass, motor lag, thrust gains, drag and downwash constants
    from ``seed`` (models.plant.uncertainty); the controllers never see them.
    """

    seed: int = bounded(0, ge=0)
    physics_rate_hz: float = bounded(1000.0, ge=100.0, le=20000.0)
    aero_rate_hz: float = bounded(500.0, gt=0.0, le=20000.0)
    downwash_set: Literal["truth", "controller", "hardware"] = "truth"
    backend: Literal["auto", "vm", "jit"] = "auto"
    firmware: FirmwareSettings = field(default_factory=FirmwareSettings)
    motors: MotorSettings = field(default_factory=MotorSettings)
    body_drag: BodyDragSettings = field(default_factory=BodyDragSettings)
    downwash: DownwashSettings = field(default_factory=DownwashSettings)
    wake: WakeSettings = field(default_factory=WakeSettings)
    descent_inflow: DescentInflowSettings = field(default_factory=DescentInflowSettings)
    rotor_drag: RotorDragSettings = field(default_factory=RotorDragSettings)
    battery_sag: BatterySagSettings = field(default_factory=BatterySagSettings)
    imu: ImuSettings = field(default_factory=ImuSettings)
    ambient: AmbientSettings = field(default_factory=AmbientSettings)
    turbulence: TurbulenceSettings = field(default_factory=TurbulenceSettings)
    below: BelowInteractionSettings = field(default_factory=BelowInteractionSettings)
    ground_effect: GroundEffectSettings = field(default_factory=GroundEffectSettings)
    floor: FloorSettings = field(default_factory=FloorSettings)
    events: EventSettings = field(default_factory=EventSettings)
    mocap: MocapSettings = field(default_factory=MocapSettings)
    radio: RadioSettings = field(default_factory=RadioSettings)
    uncertainty: UncertaintySettings = field(default_factory=UncertaintySettings)
