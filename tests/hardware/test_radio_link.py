"""Hardware checks of the cflib RadioLink on a real Crazyradio and Crazyflie, PROPS OFF.

Skipped unless CRAZYFLIE_URI is set (e.g. ``CRAZYFLIE_URI=radio://0/80/2M/E7E7E7E701``);
run with ``python -m pytest tests/hardware -m hardware``. The same code paths as a flight:
connect with the TOC cache, the rate-mode parameters written and read back, zero-thrust
setpoints streamed through the latest-value slot and the sender thread, the battery log,
the link counters. No thrust is ever commanded: the vehicle stays armed-at-zero (the
emergency-stop watchdog is not armed, so it is not locked afterwards).
"""

import math
import os
import time

import pytest

from drivers.radio.cflib_link import CflibRadioLink
from drivers.radio.setpoint import Setpoint

URI = os.environ.get("CRAZYFLIE_URI", "")
pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not URI, reason="CRAZYFLIE_URI not set"),
]
ZERO = Setpoint(0.0, 0.0, 0.0, 0)


@pytest.fixture(scope="module")
def link(tmp_path_factory):
    link = CflibRadioLink("bench", {"cf": URI}, cache_dir=tmp_path_factory.mktemp("toc"))
    link.connect(20.0)
    yield link
    link.close()


def test_connects_and_reads_back_rate_mode(link):
    assert link.param("cf", "stabilizer.controller") == 1
    assert link.param("cf", "stabilizer.estimator") == 2  # Kalman: fuses the external poses
    assert link.param("cf", "flightmode.stabModeRoll") == 0
    assert link.param("cf", "flightmode.stabModePitch") == 0
    info = link.firmware("cf")
    assert info.protocol_version >= 4 and info.release


def test_streams_zero_thrust_for_two_seconds_and_reads_the_battery(link):
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        link.send_setpoint("cf", ZERO)
        time.sleep(0.005)
    time.sleep(0.2)
    stats = link.stats("cf")
    assert stats.failed == ""
    assert stats.setpoints > 100
    assert stats.acked > 0 and stats.sent >= stats.acked + stats.lost
    assert 3.0 < stats.battery_v < 4.4
    assert -math.pi <= stats.onboard_yaw_rad <= math.pi, "stateEstimate.yaw read at connection"
