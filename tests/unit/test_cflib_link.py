"""The cflib RadioLink on the fake dongle: cflib's own radio driver, threads and queues
against emulated Crazyflies; what the emulated firmware receives is decoded with the
firmware's own decoder (models.plant.firmware_wire)."""

import math
import struct
import threading
import time

import pytest

from drivers.radio.base import LinkError
from drivers.radio.cflib_link import CflibRadioLink
from drivers.radio.fake_air import INSTANT
from drivers.radio.fake_dongle import build_fake_dongle
from drivers.radio.setpoint import Setpoint, ThrustCalibration, encode_setpoint
from models.plant import firmware_wire as wire
from models.plant.firmware import receive_rpyt
from models.plant.firmware_toc import PARAM_ID
from models.plant.firmware_wire import decode_rpyt
from models.plant.settings import FirmwareSettings

DEVID = 5
URIS = {"cf1": f"radio://{DEVID}/80/2M/E7E7E7E701", "cf2": f"radio://{DEVID}/80/2M/E7E7E7E702"}
CAL = ThrustCalibration("2026.04", 0.18)
FW = FirmwareSettings(build="thrust_upgrade_kit")
ZERO = Setpoint(0.0, 0.0, 0.0, 0)
EXPECTED_SETUP = (
    ("stabilizer.controller", 1),  # PID
    ("stabilizer.estimator", 2),  # Kalman: fuses the external poses
    ("flightmode.stabModeRoll", 0),  # rate mode
    ("flightmode.stabModePitch", 0),
)


class Received:
    """What one emulated vehicle's firmware received: (port, channel, payload) in order."""

    def __init__(self):
        self.lock = threading.Lock()
        self.packets = []

    def __call__(self, t, port, channel, data):
        with self.lock:
            self.packets.append((port, channel, bytes(data)))

    def of(self, port, channel=None):
        with self.lock:
            return [d for p, c, d in self.packets if p == port and channel in (None, c)]

    def setpoints(self):
        return [decode_rpyt(d) for d in self.of(3, 0)]

    def index(self, predicate, after=-1):
        """Position of the first packet after ``after`` that ``predicate`` accepts."""
        with self.lock:
            found = (i for i, pk in enumerate(self.packets) if i > after and predicate(*pk))
            return next(found, None)


def wait_until(condition, timeout_s=10.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.01)
    return bool(condition())


def open_link(cache, timing=INSTANT, ignore_writes=None, **kw):
    fake = build_fake_dongle(DEVID, URIS, FW, timing=timing)
    received = {}
    for name, em in fake.emulators.items():
        received[name] = Received()
        em.observers.append(received[name])
        if ignore_writes and name in ignore_writes:
            em.ignore_writes = frozenset(ignore_writes[name])
    link = CflibRadioLink("radio_t", URIS, cache_dir=cache, fake_air=fake.air, **kw)
    return link, fake, received


@pytest.fixture
def connected(tmp_path):
    link, fake, received = open_link(tmp_path)
    link.connect(20.0)
    yield link, fake, received
    link.close()


def param_writes(received, name):
    ident = struct.pack("<H", PARAM_ID[name])
    return [d for d in received.of(2, 2) if d[:2] == ident]


def test_rate_mode_is_written_and_read_back_before_the_first_thrust(connected):
    link, fake, received = connected
    link.send_setpoint("cf1", ZERO)
    link.send_setpoint("cf1", encode_setpoint(0.2, (0.0, 0.0, 0.0), CAL))
    assert wait_until(lambda: any(s.thrust > 0 for s in received["cf1"].setpoints()))
    rec = received["cf1"]
    first_thrust = rec.index(lambda p, c, d: p == 3 and decode_rpyt(d).thrust > 0)
    for name, value in EXPECTED_SETUP:
        ident = struct.pack("<H", PARAM_ID[name])
        write = rec.index(lambda p, c, d, ident=ident: (p, c) == (2, 2) and d[:2] == ident)
        read_back = rec.index(lambda p, c, d, ident=ident: (p, c) == (2, 1) and d[:2] == ident,
                              after=write)  # fmt: skip
        assert write is not None and read_back is not None and read_back < first_thrust
        assert struct.unpack("<B", param_writes(rec, name)[0][2:3])[0] == value
        assert fake.emulators["cf1"].params[name] == value


def test_the_bytes_the_vehicle_receives_carry_the_controllers_command(connected):
    """An MPC-like output (collective thrust, body rates) through the encoder, cflib and the
    fake dongle, read by the firmware's decoder: signs and thrust counts as meant."""
    link, _, received = connected
    thrust_n, rates = 0.36, (0.4, -0.2, 0.3)
    sp = encode_setpoint(thrust_n, rates, CAL)
    link.send_setpoint("cf2", sp)
    assert wait_until(lambda: received["cf2"].setpoints())
    wire = received["cf2"].setpoints()[-1]
    assert wire.thrust == sp.thrust == round(thrust_n / (4 * 0.18) * 65535)
    assert wire.roll > 0 and wire.pitch > 0 and wire.yaw < 0  # cflib negates pitch
    got = receive_rpyt(wire, FW)
    assert got.rates_rad_s == pytest.approx(rates, rel=1e-6)
    assert 4 * FW.thrust_max_per_motor_n * got.thrust_ratio == pytest.approx(thrust_n, abs=1e-4)


def test_an_emergency_stop_reaches_every_vehicle_and_drops_later_setpoints(connected):
    link, _, received = connected
    link.emergency_stop()
    for name in URIS:
        assert wait_until(lambda name=name: b"\x03" in received[name].of(9, 1)), name
    before = len(received["cf1"].setpoints())
    for _ in range(20):
        link.send_setpoint("cf1", encode_setpoint(0.3, (0.0, 0.0, 0.0), CAL))
    time.sleep(0.2)
    assert len(received["cf1"].setpoints()) == before


def test_a_vehicle_that_stops_answering_is_reported_and_the_other_keeps_flying(connected):
    link, fake, received = connected
    fake.air.silence(fake.emulators["cf2"])
    assert wait_until(lambda: link.stats("cf2").failed)
    assert "packets lost" in link.stats("cf2").failed
    link.send_setpoint("cf2", ZERO)  # never raises: the link process keeps its loop
    assert link.stats("cf1").failed == ""
    count = len(received["cf1"].setpoints())
    link.send_setpoint("cf1", Setpoint(1.0, 0.0, 0.0, 0))
    assert wait_until(lambda: len(received["cf1"].setpoints()) > count)


def test_a_stalled_radio_never_queues_stale_setpoints(connected):
    """While the dongle is stalled cflib holds one packet in flight and one in its queue; of
    the 100 setpoints put meanwhile only the newest goes out after them."""
    link, fake, received = connected
    fake.air.stall()
    try:
        time.sleep(0.05)
        start = len(received["cf1"].setpoints())
        for k in range(1, 101):
            link.send_setpoint("cf1", Setpoint(float(k), 0.0, 0.0, 0))
        time.sleep(0.3)  # under cflib's 2 s send timeout
    finally:
        fake.air.stall(False)
    assert wait_until(lambda: any(s.roll == 100.0 for s in received["cf1"].setpoints()))
    time.sleep(0.1)
    after = [s.roll for s in received["cf1"].setpoints()[start:]]
    assert after[-1] == 100.0
    assert len(after) <= 3  # in flight, in cflib's queue, the newest
    assert link.stats("cf1").superseded >= 97


def test_a_parameter_that_reads_back_differently_refuses_the_vehicle(tmp_path):
    link, _, _ = open_link(tmp_path, ignore_writes={"cf2": {"flightmode.stabModePitch"}})
    with pytest.raises(LinkError, match="cf2.*stabModePitch"):
        link.connect(20.0)
    link.close()


def test_the_toc_cache_spares_the_second_connection_the_toc_download(tmp_path):
    for attempt in range(2):
        link, _, received = open_link(tmp_path)
        link.connect(20.0)
        link.close()
        items = [d for d in received["cf1"].of(2, 0) + received["cf1"].of(5, 0) if d[0] == 2]
        if attempt == 0:
            assert items and list(tmp_path.glob("*.json"))
        else:
            assert items == []


def test_the_emergency_stop_watchdog_is_fed_once_the_vehicle_is_armed(connected):
    link, _, received = connected
    link.send_setpoint("cf1", ZERO)
    time.sleep(0.5)
    assert b"\x04" not in received["cf1"].of(9, 1)
    link.send_setpoint("cf1", encode_setpoint(0.1, (0.0, 0.0, 0.0), CAL))
    assert wait_until(lambda: received["cf1"].of(9, 1).count(b"\x04") >= 3)
    assert b"\x04" not in received["cf2"].of(9, 1)  # never armed


def test_a_hand_over_before_any_thrust_feeds_the_watchdog_too(connected):
    """A link process restarted during an onboard landing hands the vehicle over again
    without sending it thrust first: the watchdog its predecessor armed is fed on."""
    link, _, received = connected
    link.hand_over_landing("cf2", 0.0, 2.0)
    assert wait_until(lambda: received["cf2"].of(9, 1).count(b"\x04") >= 3)
    assert b"\x04" not in received["cf1"].of(9, 1)


def test_poses_and_the_hand_over_to_the_onboard_commander_reach_the_vehicle(connected):
    link, _, received = connected
    link.send_extpose("cf1", (1.0, 2.0, 0.5), (0.0, 0.0, 0.0, 1.0))
    assert wait_until(lambda: received["cf1"].of(6, 1))
    pose = received["cf1"].of(6, 1)[-1]
    assert pose[0] == 8 and struct.unpack("<7f", pose[1:29]) == (1, 2, 0.5, 0, 0, 0, 1)
    link.hand_over_landing("cf1", 0.0, 2.0)
    assert wait_until(lambda: received["cf1"].of(8))
    rec = received["cf1"]
    notify = rec.index(lambda p, c, d: (p, c) == (7, 1) and d[0] == 0)
    land = rec.index(lambda p, c, d: p == 8 and d[0] == 8)
    assert notify is not None and notify < land
    got = wire.decode(wire.CrtpPacket(8, 0, rec.of(8)[0]))
    assert (got.height_m, got.duration_s, got.use_current_yaw) == (0.0, 2.0, True), (
        "lands where it is, keeping its yaw (cflib's default yaw is 0)"
    )
    count = len(rec.setpoints())
    link.send_setpoint("cf1", ZERO)
    time.sleep(0.2)
    assert len(rec.setpoints()) == count


def test_stats_count_the_transactions_and_read_the_battery(connected):
    link, fake, _ = connected
    assert wait_until(lambda: link.stats("cf1").battery_v > 0)
    stats = link.stats("cf1")
    assert stats.battery_v == pytest.approx(FW.battery_v, abs=1e-3)
    assert stats.sent >= stats.acked + stats.lost and stats.acked > 0
    assert stats.ack_ratio == 1.0 and stats.failed == ""
    assert link.firmware("cf1").release == FW.release
    assert link.firmware("cf1").protocol_version == FW.crtp_protocol_version


def test_the_onboard_yaw_is_read_at_connection_before_any_pose(tmp_path):
    """The health log block's first sample, taken before the first external pose, gives
    the yaw the vehicle counted since power-on; later samples (the estimate has taken the
    poses' yaw by then) do not replace it."""
    link, fake, _ = open_link(tmp_path)
    yaw = {"cf1": 30.0, "cf2": -100.0}
    for name, em in fake.emulators.items():
        em.telemetry = lambda n=name: {"stateEstimate.yaw": yaw[n]}
    link.connect(20.0)
    try:
        assert link.stats("cf1").onboard_yaw_rad == pytest.approx(math.radians(30.0), abs=1e-6)
        assert link.stats("cf2").onboard_yaw_rad == pytest.approx(math.radians(-100.0), abs=1e-6)
        yaw["cf1"] = 120.0
        link.send_extpose("cf1", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        time.sleep(0.3)  # a few more health samples
        assert link.stats("cf1").onboard_yaw_rad == pytest.approx(math.radians(30.0), abs=1e-6)
    finally:
        link.close()
