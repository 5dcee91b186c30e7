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
    """One ``[radios.<name>]`` table: a Crazyradio (or a mock one) and the vehicles it serves."""

    link: Literal["mock", "cflib"] = bounded(doc="mock: simulated link; cflib: a Crazyradio")
    uri_prefix: str = bounded(doc="every vehicle URI on this radio starts so, e.g. radio://0")
    command_rate_hz: float = bounded(gt=0.0, le=1000.0, doc="commands per second per vehicle")
    vehicles: tuple[str, ...] = bounded(doc="names of the vehicles on this radio")
    capacity_packets_s: float = bounded(1000.0, gt=0.0, le=10000.0, doc="packets/s it carries")


@dataclass(frozen=True)
class FormationConfig:
    """The ``[formation]`` table: slots are offsets from the formation centre."""

    name: str = bounded(doc="formation name, e.g. I-stack")
    centre_start_m: Vec = _position(doc="formation centre when the traverse starts, world, m")
    slots: dict[str, Vec] = bounded(ge=-10.0, le=10.0, length=3, doc="vehicle -> offset, m")
    min_slot_separation_m: float = bounded(0.1, gt=0.0, le=10.0, doc="closest two slots, m")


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
    tilt_max_deg: float = bounded(60.0, gt=0.0, le=90.0, doc="largest tilt from upright, deg")
    link_min_ack_ratio: float = bounded(0.9, ge=0.0, le=1.0, doc="acked / sent warning level")
    link_max_latency_ms: float = bounded(10.0, gt=0.0, le=1000.0, doc="latency warning, ms")


MocapSource = Literal["mock", "vicon", "optitrack", "qualisys", "vrpn", "replay"]
NETWORK_MOCAP: tuple[str, ...] = ("vicon", "optitrack", "qualisys", "vrpn")


@dataclass(frozen=True)
class MocapSettings:
    """The ``[mocap]`` table."""

    source: MocapSource = bounded("mock", doc="motion-capture source")
    hostname: str = bounded("", doc="mocap server, required for vicon/optitrack/qualisys/vrpn")
    rate_hz: float = bounded(120.0, gt=0.0, le=1000.0, doc="frame rate, Hz")
    replay_log: Path | None = bounded(None, doc="flight-log directory to replay (replay)")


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
