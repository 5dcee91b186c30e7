"""Checks across the tables of a flight setup; each failure is one ConfigError (file, key).

Run after every table has passed its own validation. The order is fixed, so a file with
several faults always reports the same (first) one.
"""

from __future__ import annotations

import ipaddress
import itertools
import math
import re
from pathlib import Path

from drivers.radio.vehicle_sender import uplink_packets_s
from groundstation.config.flight import FlightConfig
from groundstation.config.hover import check_hover
from groundstation.config.tables import NETWORK_MOCAP, Vec
from groundstation.control.settings import SeparationSettings
from models import params
from models.schema import ConfigError

NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
NAME_MAX = 32  # a name goes into topics, socket and file names
RADIO_URI = re.compile(r"radio://(\d+)/(\d+)/(250K|1M|2M)(/[0-9A-Fa-f]{10})?")
MOCK_URI = re.compile(r"mock://[A-Za-z0-9_-]+")
FIRMWARE = re.compile(r"\d{4}\.\d{1,2}(\.\d+)?")
MAX_CHANNEL = 125
LINK_SCHEME = {"mock": "mock://", "cflib": "radio://"}


def check_flight(cfg: FlightConfig, controller_tables: set[str], gravity_m_s2: float) -> None:
    """Raise the first ConfigError found; ``controller_tables`` are the vehicles with a table."""
    file = cfg.source
    _names(cfg, file)
    _radios(cfg, file)
    _vehicles(cfg, file)
    _formation(cfg, file)
    _thrust(cfg, file, controller_tables, gravity_m_s2)
    check_hover(cfg, file, controller_tables, gravity_m_s2)
    _geofence(cfg, file)
    _supervisor_and_mocap(cfg, file)
    _bus(cfg, file)


def _names(cfg: FlightConfig, file: Path) -> None:
    for key, names in (("plant.radio.switched_off", cfg.plant.radio.switched_off),
                       ("plant.mocap.misaligned", cfg.plant.mocap.misaligned)):  # fmt: skip
        for name in names:
            if name not in cfg.vehicles:
                raise ConfigError(file, key, f"{name!r} is not a vehicle")
    for table, names in (("vehicles", cfg.vehicles), ("radios", cfg.radios)):
        if not names:
            raise ConfigError(file, table, f"no {table} defined")
        for name in names:
            if not NAME.fullmatch(name):
                raise ConfigError(file, f"{table}.{name}", "name must match [A-Za-z][A-Za-z0-9_-]*")
            if len(name) > NAME_MAX:
                long = f"name is {len(name)} characters, at most {NAME_MAX}"
                raise ConfigError(file, f"{table}.{name[:NAME_MAX]}...", long)
    if "default" in cfg.vehicles:
        raise ConfigError(file, "vehicles.default", "'default' is reserved for controllers")


def _radios(cfg: FlightConfig, file: Path) -> None:
    owner: dict[str, str] = {}
    for name, radio in cfg.radios.items():
        key = f"radios.{name}"
        if not radio.vehicles:
            raise ConfigError(file, f"{key}.vehicles", "lists no vehicle")
        for vehicle in radio.vehicles:
            if vehicle not in cfg.vehicles:
                raise ConfigError(
                    file, f"{key}.vehicles", f"lists unknown vehicle {vehicle!r}{_known(cfg)}"
                )
            if vehicle in owner:
                where = "twice" if owner[vehicle] == name else f"also on radios.{owner[vehicle]}"
                raise ConfigError(file, f"{key}.vehicles", f"lists {vehicle!r} {where}")
            owner[vehicle] = name
        each = uplink_packets_s(radio.command_rate_hz, radio.extpose_rate_hz,
                                radio.emergency_stop_watchdog)  # fmt: skip
        load = each * len(radio.vehicles)
        if load > radio.capacity_packets_s:
            raise ConfigError(
                file,
                f"{key}.command_rate_hz",
                f"{len(radio.vehicles)} vehicles x {each:g} packets/s ({radio.command_rate_hz:g} "
                f"Hz setpoints, {radio.extpose_rate_hz:g} Hz poses, the watchdog and cflib's "
                f"ping) = {load:g} packets/s exceeds capacity_packets_s = "
                f"{radio.capacity_packets_s:g}",
            )
        if radio.takeover == "high_level_land" and radio.extpose_rate_hz <= 0.0:
            raise ConfigError(
                file,
                f"{key}.extpose_rate_hz",
                "must be > 0 with takeover = 'high_level_land' (the onboard estimate the "
                "landing is flown from needs the poses)",
            )
        scheme = LINK_SCHEME[radio.link]
        if not radio.uri_prefix.startswith(scheme):
            raise ConfigError(
                file, f"{key}.uri_prefix", f"must start with {scheme} for link = {radio.link!r}"
            )
    for vehicle in cfg.vehicles:
        if vehicle not in owner:
            raise ConfigError(
                file,
                f"vehicles.{vehicle}",
                "is on no radio (list it in one radios.<name>.vehicles)",
            )
    cflib = [(n, r.uri_prefix) for n, r in cfg.radios.items() if r.link == "cflib"]
    for (a, pa), (b, pb) in itertools.combinations(cflib, 2):
        if _under(pa, pb) or _under(pb, pa):
            raise ConfigError(
                file, f"radios.{b}.uri_prefix", f"is the same Crazyradio as radios.{a} ({pa!r})"
            )


def _vehicles(cfg: FlightConfig, file: Path) -> None:
    seen_body: dict[str, str] = {}
    seen_uri: dict[str, str] = {}
    for name, vehicle in cfg.vehicles.items():
        key = f"vehicles.{name}"
        uri = vehicle.radio_uri
        match = RADIO_URI.fullmatch(uri)
        if not (match or MOCK_URI.fullmatch(uri)):
            raise ConfigError(
                file,
                f"{key}.radio_uri",
                f"{uri!r} is not radio://<dev>/<ch>/<rate>/<addr> or mock://<name>",
            )
        if match and int(match.group(2)) > MAX_CHANNEL:
            raise ConfigError(file, f"{key}.radio_uri", f"channel must be 0..{MAX_CHANNEL}")
        radio = cfg.radio_of(name)
        prefix = cfg.radios[radio].uri_prefix
        if not _under(uri, prefix):
            raise ConfigError(
                file,
                f"{key}.radio_uri",
                f"{uri!r} is not under radios.{radio}.uri_prefix {prefix!r}",
            )
        same = uri.lower()  # cflib reads the address's hex digits in either case
        if same in seen_uri:
            raise ConfigError(file, f"{key}.radio_uri", f"same as vehicles.{seen_uri[same]}")
        seen_uri[same] = name
        if not vehicle.mocap_body:
            raise ConfigError(file, f"{key}.mocap_body", "must not be empty")
        if vehicle.mocap_body in seen_body:
            other = seen_body[vehicle.mocap_body]
            raise ConfigError(
                file, f"{key}.mocap_body", f"{vehicle.mocap_body!r} is also vehicles.{other}'s"
            )
        seen_body[vehicle.mocap_body] = name
        if not FIRMWARE.fullmatch(vehicle.thrust.firmware):
            raise ConfigError(
                file, f"{key}.thrust.firmware", f"{vehicle.thrust.firmware!r} is not YYYY.MM[.P]"
            )
        if (
            vehicle.thrust.command_map == "counts_per_newton"
            and vehicle.thrust.counts_per_newton == 0
        ):
            raise ConfigError(
                file, f"{key}.thrust.counts_per_newton", "required (> 0) with this command_map"
            )
    for (a, va), (b, vb) in itertools.combinations(cfg.vehicles.items(), 2):
        gap = math.dist(va.pad_m, vb.pad_m)
        if gap < cfg.formation.min_slot_separation_m:
            raise ConfigError(
                file,
                f"vehicles.{b}.pad_m",
                f"is {gap:.3g} m from vehicles.{a}.pad_m; "
                f"formation.min_slot_separation_m is {cfg.formation.min_slot_separation_m:g}",
            )


def _formation(cfg: FlightConfig, file: Path) -> None:
    slots = cfg.formation.slots
    for name in slots:
        if name not in cfg.vehicles:
            raise ConfigError(file, f"formation.slots.{name}", f"no such vehicle{_known(cfg)}")
    for name in cfg.vehicles:
        if name not in slots:
            raise ConfigError(file, "formation.slots", f"no slot for vehicle {name!r}")
    for name in cfg.trajectory.traverse_override:
        if name not in cfg.vehicles:
            raise ConfigError(
                file, f"trajectory.traverse_override.{name}", f"no such vehicle{_known(cfg)}"
            )
    sep = cfg.supervisor.separation
    for (a, sa), (b, sb) in itertools.combinations(slots.items(), 2):
        gap = math.dist(sa, sb)
        if gap < cfg.formation.min_slot_separation_m:
            raise ConfigError(
                file,
                f"formation.slots.{b}",
                f"is {gap:.3g} m from slot {a}; "
                f"min_slot_separation_m is {cfg.formation.min_slot_separation_m:g}",
            )
        mpc = cfg.formation.mpc_separation
        if mpc.on and _inside_ellipsoid(sa, sb, mpc.xy_m, mpc.z_m):
            raise ConfigError(
                file,
                "formation.mpc_separation",
                f"slots {a} and {b} are inside the ellipsoid (xy_m {mpc.xy_m:g}, "
                f"z_m {mpc.z_m:g}): the controllers would push the formation apart",
            )
        if _inside_ellipsoid(sa, sb, sep.xy_m, sep.z_m):
            raise ConfigError(
                file,
                "supervisor.separation",
                f"slots {a} and {b} are inside the ellipsoid "
                f"(xy_m {sep.xy_m:g}, z_m {sep.z_m:g}): the supervisor would stop the formation",
            )


def _thrust(cfg: FlightConfig, file: Path, tables: set[str], gravity: float) -> None:
    for name, vehicle in cfg.vehicles.items():
        max_n = 4.0 * vehicle.thrust.max_thrust_per_motor_n
        hover_n = vehicle.mass_kg * gravity
        if hover_n >= max_n:
            raise ConfigError(
                file,
                f"vehicles.{name}.mass_kg",
                f"hover thrust {hover_n:.3g} N is not below "
                f"the vehicle's maximum {max_n:.3g} N (4 x thrust.max_thrust_per_motor_n)",
            )
        ctrl = cfg.controllers[name]
        key = f"controllers.{name if name in tables else 'default'}"
        if ctrl.separation != SeparationSettings():
            raise ConfigError(
                file, f"{key}.separation", "is set per formation: formation.mpc_separation"
            )
        if ctrl.thrust_max_n > max_n:
            raise ConfigError(
                file,
                f"{key}.thrust_max_n",
                f"{ctrl.thrust_max_n:g} N exceeds {name}'s maximum "
                f"{max_n:.3g} N (4 x vehicles.{name}.thrust.max_thrust_per_motor_n)",
            )
        if ctrl.thrust_max_n <= hover_n:
            raise ConfigError(
                file,
                f"{key}.thrust_max_n",
                f"{ctrl.thrust_max_n:g} N cannot hold {name}'s hover thrust {hover_n:.3g} N",
            )
        if ctrl.thrust_min_n >= ctrl.thrust_max_n:
            raise ConfigError(file, f"{key}.thrust_min_n", "must be below thrust_max_n")


def _geofence(cfg: FlightConfig, file: Path) -> None:
    fence = cfg.supervisor.geofence
    if any(lo >= hi for lo, hi in zip(fence.min_m, fence.max_m, strict=True)):
        raise ConfigError(file, "supervisor.geofence.max_m", "must exceed min_m on every axis")
    for name, vehicle in cfg.vehicles.items():
        override = name in cfg.trajectory.traverse_override
        places = (
            (f"vehicles.{name}.pad_m", vehicle.pad_m),
            (f"formation.slots.{name}", cfg.start_position(name)),
            (
                f"trajectory.traverse_override.{name}" if override else "trajectory.traverse_m",
                cfg.end_position(name),
            ),
        )
        for key, point in places:
            where = ", ".join(f"{p:.3g}" for p in point)
            if not _in_box(point, fence.min_m, fence.max_m):
                raise ConfigError(
                    file, key, f"puts {name} at [{where}], outside supervisor.geofence"
                )
            # a point in the air on the fence trips the geofence rule as soon as it is flown
            if key != f"vehicles.{name}.pad_m" and not _inside(point, fence.min_m, fence.max_m):
                raise ConfigError(
                    file, key, f"puts {name} at [{where}], on the boundary of supervisor.geofence"
                )


def _supervisor_and_mocap(cfg: FlightConfig, file: Path) -> None:
    sup, mocap = cfg.supervisor, cfg.mocap
    if sup.verdict_valid_s <= sup.verdict_period_s:
        raise ConfigError(
            file, "supervisor.verdict_valid_s", "must exceed verdict_period_s (verdicts lapse)"
        )
    fastest = min(1.0 / r.command_rate_hz for r in cfg.radios.values())
    if sup.verdict_period_s < fastest:
        raise ConfigError(
            file,
            "supervisor.verdict_period_s",
            f"{sup.verdict_period_s:g} s is below the fastest radio's command period "
            f"({fastest:.3g} s): verdicts no loop reads only load the CPU",
        )
    if sup.mocap_stale_s <= 1.0 / mocap.rate_hz:
        raise ConfigError(
            file,
            "supervisor.mocap_stale_s",
            f"must exceed one mocap frame ({1 / mocap.rate_hz:.3g} s)",
        )
    if mocap.source in NETWORK_MOCAP and not mocap.hostname:
        raise ConfigError(file, "mocap.hostname", f"required for source = {mocap.source!r}")
    _safety_limits(cfg, file)
    if mocap.source == "replay":
        if mocap.replay_log is None:
            raise ConfigError(file, "mocap.replay_log", "required for source = 'replay'")
        if not mocap.replay_log.exists():
            raise ConfigError(file, "mocap.replay_log", f"not found: {mocap.replay_log}")
    for name, radio in cfg.radios.items():
        if radio.dongle == "fake" and radio.link != "cflib":
            raise ConfigError(file, f"radios.{name}.dongle", "'fake' needs link = 'cflib'")
        if radio.dongle == "fake" and mocap.source != "mock":
            raise ConfigError(
                file,
                f"radios.{name}.dongle",
                f"is 'fake' (emulated vehicles in the mock plant) but mocap.source is "
                f"{mocap.source!r}: a dry-run needs source = 'mock'",
            )
    real = [n for n, r in cfg.radios.items() if r.link == "cflib" and r.dongle != "fake"]
    if real and mocap.source not in NETWORK_MOCAP:
        raise ConfigError(
            file,
            "mocap.source",
            f"is {mocap.source!r} but radios.{real[0]} flies real "
            "vehicles (link = 'cflib'): use a real motion-capture source "
            "(or dongle = 'fake' for a dry-run)",
        )


def _safety_limits(cfg: FlightConfig, file: Path) -> None:
    """Supervisor thresholds against physics and each other; mocap connection options."""
    sup, mocap = cfg.supervisor, cfg.mocap
    body = params.crazyflie().body_length_m
    for axis in ("xy_m", "z_m"):
        radius = getattr(sup.separation, axis)
        if radius < body:
            raise ConfigError(
                file,
                f"supervisor.separation.{axis}",
                f"{radius:g} m is smaller than a Crazyflie ({body:g} m across): two vehicles "
                "would touch before the supervisor saw them too close",
            )
    if sup.battery.critical_v >= sup.battery.warn_v:
        raise ConfigError(file, "supervisor.battery.critical_v", "must be below warn_v")
    if sup.mocap_rate_min_hz >= sup.mocap_rate_max_hz:
        raise ConfigError(file, "supervisor.mocap_rate_max_hz", "must exceed mocap_rate_min_hz")
    if not sup.mocap_rate_min_hz <= mocap.rate_hz <= sup.mocap_rate_max_hz:
        raise ConfigError(
            file,
            "mocap.rate_hz",
            f"{mocap.rate_hz:g} Hz is outside supervisor.mocap_rate_min_hz.._max_hz "
            f"({sup.mocap_rate_min_hz:g}..{sup.mocap_rate_max_hz:g}): every flight would warn",
        )
    if sup.future_tolerance_s >= sup.mocap_stale_s:
        raise ConfigError(file, "supervisor.future_tolerance_s", "must be below mocap_stale_s")
    if sup.link_dead_ack_ratio >= sup.link_min_ack_ratio:
        raise ConfigError(
            file,
            "supervisor.link_dead_ack_ratio",
            f"{sup.link_dead_ack_ratio:g} must be below link_min_ack_ratio "
            f"({sup.link_min_ack_ratio:g}): a degraded link warns before a dead one is lost",
        )
    for v, ctl in cfg.controllers.items():
        if sup.command_latency_max_ms <= 1e3 * ctl.actuation_delay_s:
            raise ConfigError(
                file,
                "supervisor.command_latency_max_ms",
                f"{sup.command_latency_max_ms:g} ms is not above the command latency "
                f"{v}'s controller models (actuation_delay_s {ctl.actuation_delay_s:g} s): "
                "every flight would trip it",
            )
    if mocap.port and mocap.source not in NETWORK_MOCAP:
        raise ConfigError(file, "mocap.port", f"is not used by source = {mocap.source!r}")
    if mocap.interface_ip:
        if mocap.source != "optitrack":
            raise ConfigError(file, "mocap.interface_ip", "is used by source = 'optitrack' only")
        try:
            ipaddress.ip_address(mocap.interface_ip)
        except ValueError:
            raise ConfigError(
                file, "mocap.interface_ip", f"{mocap.interface_ip!r} is not an IP address"
            ) from None


def _bus(cfg: FlightConfig, file: Path) -> None:
    bus = cfg.bus
    if bus.transport == "tcp" and not _loopback(bus.host) and bus.curve is None:
        raise ConfigError(
            file, "bus.curve", f"required: bus.host {bus.host!r} is not a loopback address"
        )
    if bus.curve is not None:
        for key, path in vars(bus.curve).items():
            if not path.is_file():
                raise ConfigError(file, f"bus.curve.{key}", f"not found: {path}")


def _inside_ellipsoid(a: Vec, b: Vec, xy_m: float, z_m: float) -> bool:
    dx, dy, dz = (p - q for p, q in zip(a, b, strict=True))
    return (dx * dx + dy * dy) / (xy_m * xy_m) + dz * dz / (z_m * z_m) < 1.0


def _in_box(point: Vec, lo: Vec, hi: Vec) -> bool:
    return all(a <= p <= b for a, p, b in zip(lo, point, hi, strict=True))


def _inside(point: Vec, lo: Vec, hi: Vec) -> bool:
    return all(a < p < b for a, p, b in zip(lo, point, hi, strict=True))


def _under(uri: str, prefix: str) -> bool:
    """True when ``uri`` is ``prefix`` or continues it at a path separator."""
    if uri == prefix or prefix.endswith("/"):
        return uri.startswith(prefix)
    return uri.startswith(prefix + "/")


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _known(cfg: FlightConfig) -> str:
    return f" (vehicles: {', '.join(cfg.vehicles)})"
