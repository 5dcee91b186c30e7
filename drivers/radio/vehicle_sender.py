"""The sender thread of one vehicle: from its mailbox to cflib (which may block).

Order within one turn: emergency stop (cflib ``supervisor.send_emergency_stop``: the
supervisor port from CRTP protocol 12, the localization port before), the hand-over to the
onboard high-level commander (``commander.send_notify_setpoint_stop`` then
``high_level_commander.land``), the newest setpoint (``commander.send_setpoint``), the
emergency-stop watchdog notification when due, the newest external pose when due
(``extpos.send_extpose``).

Emergency-stop watchdog policy: notifications start with the first setpoint with thrust
(the vehicle is armed) or the first hand-over (it flies: a link process restarted during a
landing its predecessor handed over, that hands it over again before any thrust, must keep
the watchdog that predecessor armed fed, or the firmware stops the landing vehicle) and
repeat every ``watchdog_period_s`` for as long as the link is open.
The firmware (supervisor.c) makes an emergency stop 1 s after the last notification once it
has received one, so a dead ground station (or a closed link) stops the motors within
1 s + one watchdog period; the vehicle is then locked and must be rebooted.
"""

from __future__ import annotations

import logging
import math
import threading
import time

from drivers.radio.mailbox import Mailbox

log = logging.getLogger(__name__)

WATCHDOG_PERIOD_S = 0.2
"""Emergency-stop watchdog notifications: one every this many seconds per armed vehicle."""
CFLIB_PING_HZ = 10.0
"""cflib's own uplink packets per connected vehicle: its latency ping (cflib
crazyflie/link_statistics.py, ``Latency._ping_thread``, every 0.1 s)."""


def uplink_packets_s(command_rate_hz: float, extpose_rate_hz: float, watchdog: bool) -> float:
    """Packets per second one flying vehicle sends up its link: setpoints, external poses,
    watchdog notifications and cflib's ping (a radio's capacity must carry them all)."""
    return (command_rate_hz + extpose_rate_hz + CFLIB_PING_HZ
            + (1.0 / WATCHDOG_PERIOD_S if watchdog else 0.0))  # fmt: skip


ESTOP_REPEATS = 3
"""Emergency stops sent per request (each is acknowledged by the radio; repeats are cheap)."""


class VehicleSender(threading.Thread):
    """Sends one vehicle's mailbox through its cflib Crazyflie ``cf``."""

    def __init__(
        self,
        vehicle: str,
        cf,
        mailbox: Mailbox,
        watchdog_period_s: float | None,
        extpose_period_s: float,
    ) -> None:
        super().__init__(name=f"sender-{vehicle}", daemon=True)
        self.vehicle = vehicle
        self.cf = cf
        self.mailbox = mailbox
        self.watchdog_period_s = watchdog_period_s
        self.extpose_period_s = extpose_period_s
        self.setpoints_sent = 0
        self.watchdog_sent = 0
        self.poses_sent = 0
        self.errors = 0
        self.last_error = ""

    def run(self) -> None:
        next_watchdog = math.inf
        next_pose = 0.0
        while True:
            now = time.monotonic()
            deadline = min(next_watchdog, now + 0.5)
            work = self.mailbox.take(deadline, pose_due=now >= next_pose)
            self._guarded(self._send_stops, work)
            if work.handover is not None and self.watchdog_period_s and math.isinf(next_watchdog):
                next_watchdog = time.monotonic()
            if work.setpoint is not None:
                sp = work.setpoint
                if self._guarded(self.cf.commander.send_setpoint, sp.roll, sp.pitch, sp.yawrate,
                                 sp.thrust):  # fmt: skip
                    self.setpoints_sent += 1
                    if sp.thrust > 0 and self.watchdog_period_s and math.isinf(next_watchdog):
                        next_watchdog = time.monotonic()
            now = time.monotonic()
            if now >= next_watchdog and not self.mailbox.estopped:
                if self._guarded(self.cf.supervisor.send_emergency_stop_watchdog):
                    self.watchdog_sent += 1
                next_watchdog = now + self.watchdog_period_s
            if work.pose is not None:
                (x, y, z), (qx, qy, qz, qw) = work.pose
                if self._guarded(self.cf.extpos.send_extpose, x, y, z, qx, qy, qz, qw):
                    self.poses_sent += 1
                next_pose = now + self.extpose_period_s
            if work.closed:
                return

    def _send_stops(self, work) -> None:
        if work.emergency_stop:
            for _ in range(ESTOP_REPEATS):
                self.cf.supervisor.send_emergency_stop()
        if work.handover is not None:
            height_m, duration_s = work.handover
            self.cf.commander.send_notify_setpoint_stop()
            self.cf.high_level_commander.land(height_m, duration_s, yaw=None)  # keep its yaw

    def _guarded(self, call, *args) -> bool:
        """Call into cflib; an exception is counted and logged, never raised (this thread
        must keep serving the vehicle)."""
        try:
            call(*args)
            return True
        except Exception as exc:  # cflib raises plain Exceptions
            self.errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            log.warning("%s: %s", self.vehicle, self.last_error)
            return False
