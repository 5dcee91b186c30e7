"""The RadioLink on cflib: one Crazyradio (``radio://<dongle>/...``) and its vehicles' links.

Connection (``connect(timeout_s)``): every vehicle's cflib Crazyflie opens its link at once on
the shared dongle, with cflib's TOC cache on disk (cflib/crazyflie/toccache.py, keyed on the
firmware's TOC CRC) so that only the first connection downloads the parameter and log tables;
then per vehicle, before anything can arm it: ``stabilizer.controller = 1`` (PID),
``stabilizer.estimator = 2`` (Kalman: it fuses the external poses) and
``flightmode.stabModeRoll = stabModePitch = 0`` (rate mode) written and read back (a read-back
that differs is a LinkError naming the vehicle: the firmware would read body rates as
angles), its firmware version and device type read, and a health log block (``pm.vbat`` and
``stateEstimate.yaw``, every ``battery_period_ms``) started; its first sample, read before
any external pose is sent, gives the yaw the vehicle counted since power-on (the pre-arm
frame check compares it with the mocap yaw: groundstation.safety.prearm).

Streaming: ``send_setpoint`` puts into the vehicle's latest-value slot (drivers.radio.mailbox)
and returns; one sender thread per vehicle (drivers.radio.vehicle_sender) hands the newest
to cflib, whose ``send_packet`` may block. The sender also feeds the firmware's
emergency-stop watchdog while the vehicle is armed and sends external poses at most at
``extpose_rate_hz``.

Health (``stats``): the dongle's transactions with each vehicle (drivers.radio.dongle meter:
sent, acked, lost, ack ratio), cflib's ping latency and link quality, the battery voltage,
and the reason when cflib gave the link up (its link-error callback: "Too many packets lost"
after 100 unacknowledged transactions in a row). A failed vehicle's setpoints are dropped:
one lost vehicle never raises in the link process's loop, so the others keep flying.

The dongle is the real one unless a fake one (drivers.radio.fake_air.FakeAir) is given: the
same cflib code then runs against emulated vehicles.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crtp.radiodriver import RadioDriver

from drivers.radio import dongle
from drivers.radio.base import LinkCounters, LinkError
from drivers.radio.cflib_setup import (
    RATE_MODE_PARAMS,
    FirmwareInfo,
    firmware_info,
    has_log_variable,
    set_and_verify,
    start_log,
)
from drivers.radio.mailbox import Mailbox
from drivers.radio.setpoint import Setpoint
from drivers.radio.vehicle_sender import WATCHDOG_PERIOD_S, VehicleSender

log = logging.getLogger(__name__)

DEFAULT_TOC_CACHE = Path.home() / ".cache" / "groundstation" / "cflib-toc"
YAW_LOG = "stateEstimate.yaw"
"""The onboard yaw estimate [deg] (estimator log group of crazyflie-firmware stabilizer.c)."""
HEALTH_WAIT_S = 1.0
"""Longest wait at connection for a vehicle's first health log sample [s]."""
SENDER_JOIN_S = 2.5
_init_lock = threading.Lock()


def dongle_index(uri: str) -> int:
    """The Crazyradio index of a ``radio://<index>/...`` URI (ValueError otherwise)."""
    if not uri.startswith("radio://"):
        raise ValueError(f"{uri!r} is not a radio:// URI")
    netloc = uri[len("radio://") :].split("/", 1)[0]
    if not netloc.isdigit():
        raise ValueError(f"{uri!r}: the dongle must be given by its index (radio://0/...)")
    return int(netloc)


def init_cflib() -> None:
    """cflib's link drivers, once per process."""
    with _init_lock:
        if not cflib.crtp.CLASSES:
            cflib.crtp.init_drivers()


@dataclass
class _Vehicle:
    name: str
    uri: str
    channel: int
    address: tuple
    cf: Crazyflie
    mailbox: Mailbox = field(default_factory=Mailbox)
    sender: VehicleSender | None = None
    connected: threading.Event = field(default_factory=threading.Event)
    failed: str = ""
    latency_ms: float = math.nan
    link_quality: float = math.nan
    battery_v: float = math.nan
    onboard_yaw_rad: float = math.nan
    health_seen: threading.Event = field(default_factory=threading.Event)
    firmware: FirmwareInfo | None = None
    logs: list = field(default_factory=list)


class CflibRadioLink:
    """A RadioLink (drivers.radio.base) on one Crazyradio through cflib.

    ``uris`` maps each vehicle to its ``radio://<dongle>/<channel>/<rate>/<address>`` URI (one
    dongle for all). ``cache_dir`` is cflib's TOC cache (None: DEFAULT_TOC_CACHE).
    ``fake_air`` replaces the dongle by a fake one; ``on_close`` are called after the links
    closed (the fake dongle's sockets). ``emergency_stop_watchdog`` feeds the firmware's
    emergency-stop watchdog while armed.
    """

    def __init__(
        self,
        radio: str,
        uris: Mapping[str, str],
        *,
        cache_dir: Path | None = None,
        fake_air=None,
        emergency_stop_watchdog: bool = True,
        extpose_rate_hz: float = 20.0,
        battery_period_ms: int = 100,
        on_close: Sequence[Callable[[], None]] = (),
    ) -> None:
        if not uris:
            raise ValueError(f"{radio}: no vehicles")
        indices = {dongle_index(u) for u in uris.values()}
        if len(indices) != 1:
            raise ValueError(f"{radio}: vehicles on several dongles {sorted(indices)}")
        self.radio = radio
        self.devid = indices.pop()
        self.uris = dict(uris)
        self.cache_dir = Path(cache_dir) if cache_dir is not None else DEFAULT_TOC_CACHE
        self.fake_air = fake_air
        self.watchdog_period_s = WATCHDOG_PERIOD_S if emergency_stop_watchdog else None
        self.extpose_period_s = 1.0 / extpose_rate_hz if extpose_rate_hz > 0 else math.inf
        self.battery_period_ms = battery_period_ms
        self.meter = dongle.DongleMeter()
        self._on_close = list(on_close)
        self._vehicles: dict[str, _Vehicle] = {}
        self._open = False
        self.connect_s = math.nan

    # --- connection -----------------------------------------------------------------------

    def connect(self, timeout_s: float, resume: bool = False) -> None:
        """Open and configure every vehicle's link (see RadioLink.connect). With ``resume``
        (a link process restarted mid-flight: the vehicles are configured and flying) the
        senders start as soon as the links are open, since commander packets need no table
        of contents; the full connection (TOCs, parameters read back, logs) completes in a
        thread behind them, and a vehicle that fails it is reported as failed."""
        t0 = time.monotonic()
        deadline = t0 + timeout_s
        dongle.attach_meter(self.devid, self.meter)
        if self.fake_air is not None:
            dongle.use_fake_dongle(self.devid, self.fake_air.make_dongle)
        init_cflib()
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        try:
            for name, uri in self.uris.items():
                self._vehicles[name] = self._open_vehicle(name, uri)
            if not resume:
                self._complete(deadline)
        except BaseException:
            self._close_links()
            raise
        for v in self._vehicles.values():
            v.sender = VehicleSender(
                v.name, v.cf, v.mailbox, self.watchdog_period_s, self.extpose_period_s
            )
            v.sender.start()
        self._open = True
        self.connect_s = time.monotonic() - t0
        if resume:
            threading.Thread(target=self._complete_behind, args=(deadline,), daemon=True,
                             name=f"{self.radio}-connect").start()  # fmt: skip

    def _complete(self, deadline: float) -> None:
        for v in self._vehicles.values():
            self._wait_connected(v, deadline)
        for v in self._vehicles.values():
            self._configure(v, deadline)
        for v in self._vehicles.values():  # the blocks run in parallel: one period in all
            if self.battery_period_ms > 0 and not v.health_seen.wait(
                max(min(deadline - time.monotonic(), HEALTH_WAIT_S), 0.0)
            ):
                log.warning("%s: %s sent no health log sample at connection", self.radio, v.name)

    def _complete_behind(self, deadline: float) -> None:
        try:
            self._complete(deadline)
        except LinkError as exc:
            for v in self._vehicles.values():
                v.failed = v.failed or str(exc)
            log.warning("%s: full connection after a restart failed: %s", self.radio, exc)

    def _open_vehicle(self, name: str, uri: str) -> _Vehicle:
        _, channel, _, address, _ = RadioDriver.parse_uri(uri)
        cf = Crazyflie(rw_cache=str(self.cache_dir))
        v = _Vehicle(name, uri, channel, dongle.address_of(address), cf)
        cf.fully_connected.add_callback(lambda _uri: v.connected.set())
        cf.connection_failed.add_callback(lambda _uri, msg: self._failed(v, msg))
        cf.connection_lost.add_callback(lambda _uri, msg: self._failed(v, msg))
        cf.link_statistics.latency_updated.add_callback(lambda ms: setattr(v, "latency_ms", ms))
        cf.link_statistics.link_quality_updated.add_callback(
            lambda q: setattr(v, "link_quality", q)
        )
        cf.open_link(uri)
        return v

    def _failed(self, v: _Vehicle, message: str) -> None:
        v.failed = v.failed or (message.strip().splitlines()[0] if message else "link lost")
        log.warning("%s: %s (%s): %s", self.radio, v.name, v.uri, v.failed)
        v.connected.set()

    def _wait_connected(self, v: _Vehicle, deadline: float) -> None:
        if not v.connected.wait(max(deadline - time.monotonic(), 0.0)):
            raise LinkError(f"{self.radio}: {v.name} ({v.uri}) did not connect in time")
        if v.failed:
            raise LinkError(f"{self.radio}: {v.name} ({v.uri}) did not connect: {v.failed}")

    def _configure(self, v: _Vehicle, deadline: float) -> None:
        for name, value in RATE_MODE_PARAMS:
            set_and_verify(v.cf, v.name, name, value, deadline)
        v.firmware = firmware_info(v.cf, v.name, deadline)

        def health(_t_ms, data):
            v.battery_v = float(data.get("pm.vbat", math.nan))
            unposed = v.sender is None or v.sender.poses_sent == 0
            if unposed and not v.health_seen.is_set() and YAW_LOG in data:
                yaw = math.radians(float(data[YAW_LOG]))
                v.onboard_yaw_rad = math.atan2(math.sin(yaw), math.cos(yaw))  # into [-pi, pi]
            v.health_seen.set()

        if self.battery_period_ms > 0:
            names = ["pm.vbat"] + ([YAW_LOG] if has_log_variable(v.cf, YAW_LOG) else [])
            period = self.battery_period_ms
            v.logs.append(start_log(v.cf, v.name, "health", names, period, health))

    # --- streaming (never blocks) ---------------------------------------------------------

    def _vehicle(self, vehicle: str) -> _Vehicle:
        v = self._vehicles.get(vehicle)
        if v is None:
            raise LinkError(f"{self.radio} does not carry {vehicle!r}")
        if not self._open:
            raise LinkError(f"{self.radio}: link not connected")
        return v

    def send_setpoint(self, vehicle: str, setpoint: Setpoint) -> None:
        v = self._vehicle(vehicle)
        if v.failed:
            v.mailbox.dropped += 1
            return
        v.mailbox.put_setpoint(setpoint)

    def send_extpose(
        self, vehicle: str, position_m: Sequence[float], quaternion_xyzw: Sequence[float]
    ) -> None:
        pose = (tuple(float(c) for c in position_m), tuple(float(c) for c in quaternion_xyzw))
        self._vehicle(vehicle).mailbox.put_pose(pose)

    def emergency_stop(self, vehicle: str | None = None) -> None:
        names = list(self._vehicles) if vehicle is None else [vehicle]
        for name in names:
            self._vehicle(name).mailbox.request_emergency_stop()

    def hand_over_landing(
        self, vehicle: str, height_m: float = 0.0, duration_s: float = 2.0
    ) -> None:
        self._vehicle(vehicle).mailbox.request_handover((float(height_m), float(duration_s)))

    # --- health and extras ----------------------------------------------------------------

    def stats(self, vehicle: str) -> LinkCounters:
        v = self._vehicles.get(vehicle)
        if v is None:
            raise LinkError(f"{self.radio} does not carry {vehicle!r}")
        sent, acked, lost, ratio = self.meter.snapshot(v.channel, v.address)
        mb = v.mailbox
        return LinkCounters(
            sent=sent, acked=acked, lost=lost, latency_ms=float(v.latency_ms), ack_ratio=ratio,
            link_quality=v.link_quality, battery_v=v.battery_v,
            setpoints=v.sender.setpoints_sent if v.sender else 0,
            superseded=mb.superseded, failed=v.failed, onboard_yaw_rad=v.onboard_yaw_rad,
        )  # fmt: skip

    def firmware(self, vehicle: str) -> FirmwareInfo | None:
        """What the vehicle's firmware said it is at connection."""
        return self._vehicle(vehicle).firmware

    def start_log(self, vehicle: str, variables: list[str], period_ms: int, on_sample) -> None:
        """A log block of ``variables`` (firmware log names) every ``period_ms``;
        ``on_sample(firmware ms, {name: value})`` runs in cflib's incoming-packet thread."""
        v = self._vehicle(vehicle)
        name = f"log{len(v.logs)}"
        v.logs.append(start_log(v.cf, v.name, name, variables, period_ms, on_sample))

    def param(self, vehicle: str, name: str) -> float:
        """A firmware parameter's value as cflib last read it."""
        return float(self._vehicle(vehicle).cf.param.get_value(name))

    def set_param(self, vehicle: str, name: str, value: float, timeout_s: float = 2.0) -> None:
        """Write a firmware parameter and read it back (LinkError when it differs)."""
        v = self._vehicle(vehicle)
        set_and_verify(v.cf, v.name, name, value, time.monotonic() + timeout_s)

    # --- closing --------------------------------------------------------------------------

    def close(self) -> None:
        """Let the senders finish what is pending (an emergency stop), then close the links
        (cflib sends a last zero setpoint) and give the dongle back."""
        self._open = False
        for v in self._vehicles.values():
            v.mailbox.close()
        for v in self._vehicles.values():
            if v.sender is not None:
                v.sender.join(SENDER_JOIN_S)
        self._close_links()

    def _close_links(self) -> None:
        for v in self._vehicles.values():
            try:
                v.cf.close_link()
            except Exception as exc:  # a link cflib already gave up on
                log.warning("%s: closing %s: %s", self.radio, v.name, exc)
        dongle.detach_meter(self.devid, self.meter)
        if self.fake_air is not None:
            dongle.release_fake_dongle(self.devid)
        for call in self._on_close:
            call()
        self._on_close.clear()
