"""The radio-link edge: what a link process needs from a Crazyradio and its vehicles.

One RadioLink is one Crazyradio dongle (real, or the fake one of a dry-run: the same cflib
code runs on both) and the links of every vehicle on it. Units: setpoints in firmware units
(drivers.radio.setpoint), positions in m (world frame, z up), quaternions [qx, qy, qz, qw].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from drivers.radio.setpoint import Setpoint


class LinkError(RuntimeError):
    """A link that cannot connect, or a vehicle that refuses its configuration."""


@dataclass(frozen=True)
class LinkCounters:
    """One vehicle's link health since it opened (LinkStats carries the first four on the bus).

    ``sent``, ``acked``, ``lost`` count radio transactions with the vehicle as the dongle
    made them (setpoints, polls, parameter and log traffic): ``lost`` is a transaction with
    no acknowledgement after the dongle's retries (cflib sends it again), so acked + lost <=
    sent. ``ack_ratio`` is acked / (acked + lost) over the last ACK_WINDOW transactions
    (NaN before any). ``latency_ms`` is cflib's ping round trip (95th percentile of the
    recent pings, link_statistics.Latency), ``link_quality`` cflib's retry-based link quality
    [0, 100] (radio_link_statistics). ``battery_v`` is the vehicle's ``pm.vbat`` log (NaN
    until the first sample). ``setpoints`` counts setpoints handed to cflib, ``superseded``
    those replaced by a newer one before cflib could take them (newest wins). ``failed`` is
    why the link is gone ("" while it is healthy), e.g. cflib's "Too many packets lost".
    ``onboard_yaw_rad`` is the vehicle's own yaw estimate (``stateEstimate.yaw``) as it read
    at connection, before the first external pose: the yaw it has counted since power-on
    (NaN: not read), for the pre-arm frame check.
    """

    sent: int = 0
    acked: int = 0
    lost: int = 0
    latency_ms: float = math.nan
    ack_ratio: float = math.nan
    link_quality: float = math.nan
    battery_v: float = math.nan
    setpoints: int = 0
    superseded: int = 0
    failed: str = ""
    onboard_yaw_rad: float = math.nan


ACK_WINDOW = 200
"""Transactions in the window of LinkCounters.ack_ratio."""


class RadioLink(Protocol):
    """One radio carrying the setpoints of its vehicles (firmware units, see setpoint.py).

    Every method may be called from any thread. ``send_setpoint``, ``send_extpose``,
    ``emergency_stop`` and ``hand_over_landing`` never block: they hand over to the link's
    sender threads and return at once.
    """

    def connect(self, timeout_s: float) -> None:
        """Open the link to every vehicle and configure it for body-rate flight; raise
        LinkError (naming the vehicle) when that fails within ``timeout_s``."""

    def send_setpoint(self, vehicle: str, setpoint: Setpoint) -> None:
        """Send ``setpoint`` to ``vehicle`` as soon as the radio can (the newest wins)."""

    def stats(self, vehicle: str) -> LinkCounters:
        """The vehicle's link health."""

    def firmware(self, vehicle: str):
        """What the vehicle's firmware said it is at connection (``release`` and
        ``device_type`` strings; drivers.radio.cflib_setup.FirmwareInfo), None before."""

    def close(self) -> None:
        """Stop using the link (the firmware's watchdogs then stop the vehicles)."""

    def emergency_stop(self, vehicle: str | None = None) -> None:
        """The firmware's emergency stop to ``vehicle`` (None: every vehicle): motors off,
        locked until the vehicle is rebooted. Setpoints to it are dropped from then on."""

    def send_extpose(
        self, vehicle: str, position_m: Sequence[float], quaternion_xyzw: Sequence[float]
    ) -> None:
        """The vehicle's motion-capture pose for its onboard estimator (the newest wins,
        sent at most at the link's extpose rate)."""

    def hand_over_landing(self, vehicle: str, height_m: float = 0.0, duration_s: float = 2.0):
        """Hand the vehicle to its onboard high-level commander to land: the setpoint-stop
        notification, then ``land(height_m, duration_s)``. Setpoints to it are dropped from
        then on."""
