"""The plant's firmware model: its own decoder of the wire, and what the firmware does with
packets (angle mode at boot, rate-mode parameters, emergency stop and its watchdog, the
per-motor minimum thrust, the build's THRUST_MAX against a mismatched ground calibration)."""

import math
import struct

import numpy as np
import pytest

from drivers.radio.setpoint import ThrustCalibration, encode_setpoint
from models import params
from models.plant import firmware_wire as wire
from models.plant.firmware import receive_rpyt
from models.plant.firmware_toc import PARAM_ID, boot_params
from models.plant.plant import Plant
from models.plant.settings import FirmwareSettings, PlantSettings
from models.plant.vehicle import VehicleSpec

VP = params.crazyflie()
WEIGHT = VP.mass_kg * params.environment().gravity_m_s2
FW = FirmwareSettings()
GROUND = ThrustCalibration("2026.04", 0.18)


def plant_of(build="thrust_upgrade_kit"):
    settings = PlantSettings(backend="vm", firmware=FirmwareSettings(build=build))
    return Plant(settings, [VehicleSpec("cf1", VP, None, (0.0, 0.0, 1.0))])


@pytest.fixture(scope="module")
def plant():
    return plant_of()


def rpyt(roll, pitch, yaw, thrust):
    """A legacy setpoint payload as the firmware's struct lays it out."""
    return struct.pack("<fffH", roll, pitch, yaw, thrust)


def packet(port, channel, data):
    return wire.CrtpPacket(port, channel, data)


def param_write(name, value):
    return packet(2, 2, struct.pack("<HB", PARAM_ID[name], value))


def fly(plant, state, packets, duration, period=0.0025):
    """Send ``packets(t)`` (a list, or a callable of plant time) every period."""
    events = []
    t_end = state.t_s + duration
    while state.t_s < t_end - 1e-9:
        items = packets(state.t_s) if callable(packets) else packets
        state, ev = plant.step(state, {"cf1": items} if items else {}, state.t_s + period)
        events += ev
    return state, events


def body_rates(plant, state):
    return plant.true_state(state, "cf1")[10:13]


def roll_deg(plant, state):
    qx, qy, qz, qw = plant.true_state(state, "cf1")[6:10]
    return math.degrees(math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy)))


def hover_payload(rates=(0.0, 0.0, 0.0), thrust=WEIGHT):
    return bytes(encode_setpoint(thrust, rates, GROUND))


# --- the decoder -----------------------------------------------------------------------


def test_the_decoder_reads_the_firmware_structs():
    assert wire.decode_rpyt(rpyt(1.5, -2.0, 3.0, 4000)) == wire.Rpyt(1.5, -2.0, 3.0, 4000)
    assert wire.decode(packet(3, 0, rpyt(1.0, 2.0, 3.0, 5))) == wire.Rpyt(1.0, 2.0, 3.0, 5)
    assert wire.decode(param_write("flightmode.stabModeRoll", 0)) == wire.ParamWrite(
        "flightmode.stabModeRoll", 0.0
    )
    assert wire.decode(packet(9, 1, b"\x03")) == wire.EmergencyStop("supervisor")
    assert wire.decode(packet(6, 1, b"\x03")) == wire.EmergencyStop("localization")
    assert wire.decode(packet(9, 1, b"\x04")) == wire.EmergencyStopWatchdog("supervisor")
    pose = wire.decode(packet(6, 1, b"\x08" + struct.pack("<7f", 1, 2, 3, 0, 0, 0, 1)))
    assert pose == wire.ExtPose((1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0))
    land = wire.decode(packet(8, 0, struct.pack("<BBff?f", 8, 0, 0.1, 0.0, False, 2.5)))
    assert land == wire.HighLevelLand(pytest.approx(0.1), 2.5, 0.0, False, 0)
    assert wire.decode(packet(7, 1, struct.pack("<BI", 0, 100))) == wire.NotifySetpointStop(100)
    assert isinstance(wire.decode(packet(3, 0, b"\x00\x01")), wire.Undecoded)
    with pytest.raises(ValueError):
        wire.decode_rpyt(b"\x00" * 13)


def test_the_legacy_commander_semantics():
    got = receive_rpyt(wire.Rpyt(10.0, 20.0, 30.0, 30000), FW)
    # roll on body x; pitch is the legacy axis (-gyro.y); yaw rate negated on reception
    assert got.rates_rad_s == pytest.approx(
        (math.radians(10.0), -math.radians(20.0), -math.radians(30.0))
    )
    assert receive_rpyt(wire.Rpyt(0, 0, 0, 999), FW).thrust_ratio == 0.0
    assert receive_rpyt(wire.Rpyt(0, 0, 0, 65535), FW).thrust_ratio == 60000 / 65535
    assert receive_rpyt(wire.Rpyt(0, 0, 0, 0), FW).zero_thrust
    assert isinstance(receive_rpyt(wire.Rpyt(math.nan, 0, 0, 0), FW), str)


# --- what the firmware does --------------------------------------------------------------


def test_a_body_rate_read_in_angle_mode_is_an_angle(plant):
    """At boot (stabModeRoll = ANGLE) a roll of 10 is a 10 deg attitude held still; in rate
    mode it is 10 deg/s and the vehicle keeps rolling."""
    roll = hover_payload((math.radians(10.0), 0.0, 0.0))
    booted = plant.initial_state(airborne=True, params=boot_params())
    state, _ = fly(plant, booted, [roll], 1.5)
    assert roll_deg(plant, state) == pytest.approx(10.0, abs=1.5)
    assert abs(math.degrees(body_rates(plant, state)[0])) < 2.0
    state, _ = fly(plant, plant.initial_state(airborne=True), [roll], 1.5)
    assert math.degrees(body_rates(plant, state)[0]) == pytest.approx(10.0, abs=2.0)
    assert roll_deg(plant, state) > 12.0


def test_writing_the_rate_mode_parameters_switches_the_axes(plant):
    booted = plant.initial_state(airborne=True, params=boot_params())
    writes = [param_write("flightmode.stabModeRoll", 0), param_write("flightmode.stabModePitch", 0)]
    state, events = plant.step(booted, {"cf1": writes}, booted.t_s)
    assert [e.kind for e in events] == ["param_set", "param_set"]
    state, _ = fly(plant, state, [hover_payload((math.radians(10.0), 0.0, 0.0))], 1.5)
    assert math.degrees(body_rates(plant, state)[0]) == pytest.approx(10.0, abs=2.0)


def test_an_emergency_stop_locks_the_vehicle_until_reboot(plant):
    state = plant.initial_state(airborne=True)
    state, events = fly(plant, state, [packet(9, 1, b"\x03"), hover_payload()], 0.05)
    assert "emergency_stop" in [e.kind for e in events]
    # zero thrust then thrust: a locked supervisor ignores both
    state, _ = fly(plant, state, [hover_payload(thrust=0.0)], 0.05)
    state, _ = fly(plant, state, [hover_payload()], 0.5)
    assert plant.firmware_mode(state, "cf1") == "locked"
    assert not plant.rotor_commands(state).any()
    assert plant.true_state(state, "cf1")[2] < 0.9  # falling


def test_the_emergency_stop_watchdog_stops_a_vehicle_that_is_no_longer_fed(plant):
    state = plant.initial_state(airborne=True)

    def fed(t):
        return [packet(9, 1, b"\x04"), hover_payload()] if t < 1.0 else [hover_payload()]

    state, events = fly(plant, state, fed, 2.2)
    kinds = [e.kind for e in events]
    assert kinds.count("es_watchdog_armed") == 1
    assert kinds.count("emergency_stop") == 1
    stop = next(e for e in events if e.kind == "emergency_stop")
    assert 1.99 <= stop.t_s <= 2.01  # 1 s after the last notification (t < 1 s)
    assert plant.firmware_mode(state, "cf1") == "locked"


def test_a_fed_watchdog_keeps_the_vehicle_flying(plant):
    state = plant.initial_state(airborne=True)

    def fed(t):
        return (
            [packet(9, 1, b"\x04"), hover_payload()]
            if round(t / 0.0025) % 80 == 0
            else [hover_payload()]
        )

    state, events = fly(plant, state, fed, 2.5)
    assert "emergency_stop" not in [e.kind for e in events]
    assert plant.firmware_mode(state, "cf1") == "rate"


def test_a_motor_asked_for_less_than_thrust_min_does_not_spin(plant):
    fw = plant.settings.firmware
    below = 4 * fw.thrust_min_per_motor_n * 0.8
    above = 4 * fw.thrust_min_per_motor_n * 1.5
    state = plant.initial_state(airborne=True)
    state, _ = fly(plant, state, [hover_payload(thrust=below)], 0.02)
    assert not plant.rotor_commands(state).any()
    state, _ = fly(plant, state, [hover_payload(thrust=above)], 0.02)
    np.testing.assert_allclose(plant.rotor_commands(state), above / 4, rtol=0.05)


def test_the_plant_uses_its_firmware_build_not_the_ground_calibration():
    """The ground believes the upgrade kit's 0.18 N per motor; a stock 2.1+ build (0.12 N)
    makes its hover command two thirds of the weight, and the vehicle sinks."""
    stock = plant_of("cf21_plus")
    state, _ = fly(stock, stock.initial_state(airborne=True), [hover_payload()], 0.5)
    assert stock.rotor_commands(state).sum() == pytest.approx(WEIGHT * 0.12 / 0.18, rel=0.05)
    assert stock.true_state(state, "cf1")[2] < 0.8
    kit = plant_of("thrust_upgrade_kit")
    state, _ = fly(kit, kit.initial_state(airborne=True), [hover_payload()], 0.5)
    assert kit.true_state(state, "cf1")[2] == pytest.approx(1.0, abs=0.02)
