"""The typed tables of a flight setup file, one frozen dataclass per TOML table.

Units are SI unless a key's suffix says otherwise (``_deg``, ``_ms``, ``_hz``). Positions are
in the world frame W (z up, m). Relative paths are taken from the config file's directory and
stored resolved. Per-table bounds live here; checks that span tables are in ``checks.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from drivers.radio.setpoint import ThrustCalibration
from groundstation.control.settings import SeparationSettings
from models.schema import bounded

Vec = tuple[float, ...]


def _position(default: Vec | None = None, doc: str = "") -> Vec:
    """A world-frame point or displacement [x, y, z] within 100 m of the origin."""
    if default is None:
        return bounded(ge=-100.0, le=100.0, length=3, doc=doc)
    return bounded(default, ge=-100.0, le=100.0, length=3, doc=doc)


@dataclass(frozen=True)
class VehicleConfig:
    """One ``[vehicles.<name>]`` table."""

    radio_uri: str = bounded(doc="cflib URI radio://<dev>/<channel>/<rate>/<address> or mock://")
    mocap_body: str = bounded(doc="rigid-body name in the motion-capture system")
    mass_kg: float = bounded(gt=0.005, le=1.0, doc="take-off mass, kg")
    pad_m: Vec = _position(doc="take-off pad, world frame, m")
    thrust: ThrustCalibration = bounded(doc="thrust calibration table")


@dataclass(frozen=True)
class RadioConfig:
    """One ``[radios.<name>]`` table: a Crazyradio and the vehicles it serves.

    ``link = "cflib"`` flies through cflib on the dongle ``dongle`` names: "crazyradio" (the
    USB one, the default) or "fake" (the dry-run's fake dongle, drivers.radio.fake_dongle:
    the same cflib code against emulated vehicles and the mock plant). ``link = "mock"``
    was the bus-level mock link; it is no longer built (use "cflib" with dongle = "fake").
    ``takeover`` is what the link process does with a vehicle whose controller is lost in
    the air (groundstation.loop.link_guard): ``guided``, its own guided descent, or
    ``high_level_land``, the same sideways move and wait, then the landing handed to the
    vehicle's onboard high-level commander (needs ``extpose_rate_hz`` > 0).
    """

    link: Literal["mock", "cflib"] = bounded(doc="cflib: a Crazyradio through cflib")
    uri_prefix: str = bounded(doc="every vehicle URI on this radio starts so, e.g. radio://0")
    command_rate_hz: float = bounded(gt=0.0, le=1000.0, doc="commands per second per vehicle")
    vehicles: tuple[str, ...] = bounded(doc="names of the vehicles on this radio")
    capacity_packets_s: float = bounded(1000.0, gt=0.0, le=10000.0, doc="packets/s it carries")
    dongle: Literal["crazyradio", "fake"] = bounded("crazyradio", doc="USB dongle or the fake")
    toc_cache_dir: Path | None = bounded(None, doc="cflib TOC cache; none: ~/.cache/...")
    extpose_rate_hz: float = bounded(20.0, ge=0.0, le=500.0, doc="external poses per second")
    emergency_stop_watchdog: bool = bounded(True, doc="feed the firmware's watchdog when armed")
    takeover: Literal["guided", "high_level_land"] = bounded(
        "guided", doc="a lost controller's descent: the link flies it, or the firmware lands"
    )
    handover_speed_m_s: float = bounded(
        0.3, gt=0.0, le=1.0, doc="mean descent speed of a high-level landing, m/s"
    )


@dataclass(frozen=True)
class FormationConfig:
    """The ``[formation]`` table: slots are offsets from the formation centre."""

    name: str = bounded(doc="formation name, e.g. I-stack")
    centre_start_m: Vec = _position(doc="formation centre when the traverse starts, world, m")
    slots: dict[str, Vec] = bounded(ge=-10.0, le=10.0, length=3, doc="vehicle -> offset, m")
    min_slot_separation_m: float = bounded(0.1, gt=0.0, le=10.0, doc="closest two slots, m")
    thrust_margin_m_s2: float = bounded(
        1.0, ge=0.0, le=20.0, doc="upward acceleration each slot must keep in reserve, m/s^2"
    )
    mpc_separation: SeparationSettings = bounded(
        SeparationSettings(), doc="ellipsoid each controller keeps from its neighbours (off)"
    )


@dataclass(frozen=True)
class TrajectorySettings:
    """The ``[trajectory]`` table: take off, settle in the slots, traverse, hold, land.

    The traverse cruises at speed_m_s with smoothstep velocity ramps of ``ramp_s`` at both
    ends, so it lasts ``traverse_s = |traverse_m| / speed_m_s + ramp_s`` for the whole team; an
    entry of ``traverse_override`` changes that vehicle's displacement over the same duration.
    """

    takeoff_s: float = bounded(gt=0.0, le=60.0, doc="pad to slot, s")
    settle_s: float = bounded(ge=0.0, le=600.0, doc="hover in the slots before the traverse, s")
    traverse_m: Vec = _position(doc="displacement of the formation centre, world, m")
    speed_m_s: float = bounded(gt=0.0, le=5.0, doc="traverse speed of the centre, m/s")
    hold_end_s: float = bounded(ge=0.0, le=600.0, doc="hover at the end of the traverse, s")
    land_s: float = bounded(gt=0.0, le=60.0, doc="end slot to the floor, s")
    traverse_override: dict[str, Vec] = _position({}, doc="vehicle -> own displacement, m")
    ramp_s: float = bounded(0.5, gt=0.0, le=10.0, doc="speed-up and slow-down of the traverse, s")

    @property
    def traverse_s(self) -> float:
        """Duration of the traverse [s]."""
        return math.dist(self.traverse_m, (0.0, 0.0, 0.0)) / self.speed_m_s + self.ramp_s

    @property
    def duration_s(self) -> float:
        """Take-off to touch-down [s]."""
        return self.takeoff_s + self.settle_s + self.traverse_s + self.hold_end_s + self.land_s


@dataclass(frozen=True)
class Separation:
    """Axis-aligned ellipsoid around each vehicle that no other vehicle may enter [m]."""

    xy_m: float = bounded(gt=0.0, le=5.0, doc="horizontal radius, m")
    z_m: float = bounded(gt=0.0, le=5.0, doc="vertical radius, m")


@dataclass(frozen=True)
class Geofence:
    """Axis-aligned box every vehicle must stay in, world frame [m]."""

    min_m: Vec = _position(doc="lowest corner [x, y, z], m")
    max_m: Vec = _position(doc="highest corner [x, y, z], m")


Action = Literal["warn", "hold", "hold_all", "land", "land_all", "cut", "cut_all"]
"""What a rule does when it trips: warn; hold (hold position), land (leave the stack sideways,
then descend) or cut (zero thrust) for the vehicle concerned or, with ``_all``, for every
vehicle. A rule about the whole team (frame rate, a process) applies its action to all."""


@dataclass(frozen=True)
class SupervisorActions:
    """The ``[supervisor.actions]`` table: each rule's action (docs/safety.md says why).

    Fixed, not configurable: a tumbling vehicle, and one still outside the geofence and moving
    away ``geofence_grace_s`` after it tripped, is cut alone; a vehicle whose radio link is
    dead is lost (cut, and the vehicles above and below it in its column land); the vehicles
    below a cut one (in its downwash column) land; a silent non-critical process (the viewer)
    warns.
    """

    separation: Action = bounded("land_all", doc="two vehicles inside the ellipsoid")
    geofence: Action = bounded("land", doc="a vehicle outside, or about to leave, the box")
    mocap_stale: Action = bounded("land_all", doc="a vehicle without a valid pose")
    mocap_rate: Action = bounded("warn", doc="frame rate outside its band, or no health")
    mocap_occlusion: Action = bounded("warn", doc="a body occluded too often")
    mocap_outliers: Action = bounded("warn", doc="poses rejected by the outlier gate")
    future_stamp: Action = bounded("warn", doc="states stamped ahead of the clock")
    heartbeat: Action = bounded("land_all", doc="a critical process silent or failed")
    link: Action = bounded("warn", doc="ack ratio below, or latency above, its limit")
    battery_warn: Action = bounded("warn", doc="load-compensated voltage below warn_v")
    battery_critical: Action = bounded("land", doc="load-compensated voltage below critical_v")
    controller_failure: Action = bounded("land", doc="solver failures, plan run out")
    controller_late: Action = bounded("warn", doc="late ticks above their fraction")
    command_latency: Action = bounded("land", doc="command latency past the controllers' margin")
    hover_thrust: Action = bounded("land", doc="hover thrust far from what should hold it")


@dataclass(frozen=True)
class BatteryLimits:
    """The ``[supervisor.battery]`` table: limits on the open-circuit voltage estimated from
    the measured voltage and the commanded thrust (models/plant/battery.py)."""

    warn_v: float = bounded(3.8, ge=3.0, le=4.2, doc="Crazyswarm2 voltage_warning, V")
    critical_v: float = bounded(3.7, ge=3.0, le=4.2, doc="Crazyswarm2 voltage_critical, V")
    internal_resistance_ohm: float = bounded(0.1, ge=0.0, le=1.0, doc="power path, ohm")
    persist_s: float = bounded(1.0, ge=0.0, le=30.0, doc="below a limit this long, s")


@dataclass(frozen=True)
class HoverThrustLimits:
    """The ``[supervisor.hover_thrust]`` table: the commanded thrust against what should hold
    the vehicle (weight minus the modelled interaction; groundstation/safety/hover_watch.py)."""

    band: float = bounded(0.25, gt=0.0, le=1.0, doc="ratio outside 1 +- band: far")
    persist_s: float = bounded(2.0, gt=0.0, le=30.0, doc="far this long: the action, s")
    time_constant_s: float = bounded(1.0, gt=0.0, le=10.0, doc="low-pass of the ratio, s")


@dataclass(frozen=True)
class PrearmLimits:
    """The ``[supervisor.prearm]`` table: identity and frame checks before arming."""

    pad_tolerance_m: float = bounded(0.05, gt=0.0, le=0.5, doc="body to its pad, m")
    max_tilt_deg: float = bounded(10.0, gt=0.0, le=45.0, doc="body z from world z on the pad")
    yaw_tolerance_deg: float = bounded(20.0, gt=0.0, le=90.0, doc="mocap vs onboard yaw, deg")
    timing_check: bool = bounded(True, doc="take off only if the controllers keep their rates")
    late_tick_max_fraction: float = bounded(
        0.25, ge=0.0, le=1.0, doc="late ticks fraction of the take-off rehearsal on the pads"
    )
    timing_window_s: float = bounded(1.0, ge=0.2, le=10.0, doc="rehearsal measured over, s")
    timing_wait_s: float = bounded(10.0, ge=0.0, le=120.0, doc="wait for the rates, s")


@dataclass(frozen=True)
class SupervisorSettings:
    """The ``[supervisor]`` table: thresholds of the safety rules (per formation)."""

    separation: Separation = bounded(doc="separation ellipsoid of this formation")
    geofence: Geofence = bounded(doc="flight volume")
    mocap_stale_s: float = bounded(0.1, gt=0.0, le=2.0, doc="no valid frame for this long, s")
    heartbeat_timeout_s: float = bounded(0.5, gt=0.0, le=10.0, doc="silent process, s")
    verdict_period_s: float = bounded(0.02, gt=0.0, le=1.0, doc="verdict publish period, s")
    verdict_valid_s: float = bounded(0.1, gt=0.0, le=2.0, doc="radios act on a verdict, s")
    failsafe: Literal["land", "cut"] = bounded("land", doc="action when verdicts stop")
    tilt_max_deg: float = bounded(60.0, gt=0.0, le=90.0, doc="tumble: tilt from upright, deg")
    tumble_s: float = bounded(1.0, gt=0.0, le=10.0, doc="tumble: tilted this long, s")
    link_min_ack_ratio: float = bounded(0.9, ge=0.0, le=1.0, doc="acked / sent warning level")
    link_max_latency_ms: float = bounded(10.0, gt=0.0, le=1000.0, doc="latency warning, ms")
    link_dead_s: float = bounded(0.2, gt=0.0, le=5.0, doc="no ack this long: link dead, s")
    link_dead_ack_ratio: float = bounded(
        0.1, ge=0.0, le=1.0, doc="ack ratio at or below this for link_dead_s: link dead"
    )
    future_tolerance_s: float = bounded(0.01, gt=0.0, le=1.0, doc="state ahead of the clock, s")
    mocap_rate_min_hz: float = bounded(80.0, gt=0.0, le=1000.0, doc="frame rate band, Hz")
    mocap_rate_max_hz: float = bounded(125.0, gt=0.0, le=1000.0, doc="frame rate band, Hz")
    mocap_occlusion_max: float = bounded(0.2, ge=0.0, le=1.0, doc="occluded frames fraction")
    mocap_health_timeout_s: float = bounded(1.0, gt=0.0, le=10.0, doc="no MocapHealth, s")
    geofence_lookahead_s: float = bounded(0.5, ge=0.0, le=5.0, doc="position + v x this, s")
    geofence_grace_s: float = bounded(1.0, gt=0.0, le=10.0, doc="outside: land -> cut after, s")
    downwash_radius_m: float = bounded(0.25, ge=0.1, le=2.0, doc="column below a cut vehicle, m")
    controller_window_s: float = bounded(1.0, gt=0.0, le=10.0, doc="controller figures over, s")
    solver_fail_max_fraction: float = bounded(0.2, ge=0.0, le=1.0, doc="failed solves fraction")
    late_tick_max_fraction: float = bounded(0.5, ge=0.0, le=1.0, doc="late ticks fraction")
    command_latency_max_ms: float = bounded(
        30.0, gt=0.0, le=1000.0, doc="tick to firmware latency: the stack oscillates, ms"
    )
    actions: SupervisorActions = bounded(SupervisorActions(), doc="each rule's action")
    battery: BatteryLimits = bounded(BatteryLimits(), doc="battery limits")
    prearm: PrearmLimits = bounded(PrearmLimits(), doc="pre-arm check limits")
    hover_thrust: HoverThrustLimits = bounded(HoverThrustLimits(), doc="hover-thrust watch")


MocapSource = Literal["mock", "vicon", "optitrack", "qualisys", "vrpn", "replay"]
NETWORK_MOCAP: tuple[str, ...] = ("vicon", "optitrack", "qualisys", "vrpn")


@dataclass(frozen=True)
class MocapGate:
    """The ``[mocap.gate]`` table: the outlier gate of groundstation/loop/estimator.py."""

    max_speed_m_s: float = bounded(10.0, gt=0.0, le=100.0, doc="no faster, m/s")
    max_accel_m_s2: float = bounded(40.0, gt=0.0, le=1000.0, doc="no harder, m/s^2")
    max_rate_rad_s: float = bounded(35.0, gt=0.0, le=200.0, doc="no faster turn, rad/s")
    slack_m: float = bounded(0.03, ge=0.0, le=1.0, doc="noise and filter lag, m")
    slack_rad: float = bounded(0.1, ge=0.0, le=3.2, doc="attitude noise, rad")
    swap_radius_m: float = bounded(0.05, ge=0.0, le=1.0, doc="onto another vehicle, m")
    future_s: float = bounded(0.05, ge=0.0, le=1.0, doc="stamped further ahead: refused, s")


@dataclass(frozen=True)
class MocapSettings:
    """The ``[mocap]`` table."""

    source: MocapSource = bounded("mock", doc="motion-capture source")
    hostname: str = bounded("", doc="mocap server, required for vicon/optitrack/qualisys/vrpn")
    port: int = bounded(0, ge=0, le=65535, doc="server port; 0: the system's default")
    interface_ip: str = bounded("", doc="optitrack only: local interface address")
    connect_timeout_s: float = bounded(5.0, gt=0.0, le=60.0, doc="give up connecting after, s")
    rate_hz: float = bounded(120.0, gt=0.0, le=1000.0, doc="frame rate, Hz")
    replay_log: Path | None = bounded(None, doc="flight-log directory to replay (replay)")
    gate: MocapGate = bounded(MocapGate(), doc="outlier gate")


@dataclass(frozen=True)
class CurveKeys:
    """ZeroMQ CURVE key files (``zmq.auth`` format) for a bus that leaves the machine."""

    server_public_key_file: Path = bounded(doc="server public key")
    server_secret_key_file: Path = bounded(doc="server secret key")
    client_public_key_file: Path = bounded(doc="client public key")
    client_secret_key_file: Path = bounded(doc="client secret key")


@dataclass(frozen=True)
class BusSettings:
    """The ``[bus]`` table: how processes reach each other."""

    transport: Literal["ipc", "tcp"] = bounded("ipc", doc="ipc sockets or tcp")
    ipc_dir: Path | None = bounded(None, doc="socket directory; none: a fresh one per run")
    host: str = bounded("127.0.0.1", doc="tcp host")
    base_port: int = bounded(47000, ge=1024, le=65000, doc="first tcp port")
    curve: CurveKeys | None = bounded(None, doc="required when host is not loopback")


@dataclass(frozen=True)
class LoggingSettings:
    """The ``[logging]`` table."""

    directory: Path = bounded(Path("logs"), doc="flight logs go in a run folder in here")


@dataclass(frozen=True)
class ViewerSettings:
    """The ``[viewer]`` table (rerun)."""

    mode: Literal["save", "spawn", "off"] = bounded("off", doc="save a .rrd, spawn a viewer")
    rate_hz: float = bounded(30.0, gt=0.0, le=500.0, doc="viewer update rate, Hz")
    recording_path: Path | None = bounded(None, doc="file for mode = save")
