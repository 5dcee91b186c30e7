"""Ground-side send_setpoint encoding and the firmware's inverse (FACTS.md section 5)."""

import math
import struct

import numpy as np
import pytest
from cflib.crazyflie.commander import Commander

from drivers.radio.setpoint import (
    FIRMWARE_THRUST_MAX_COUNTS,
    Setpoint,
    ThrustCalibration,
    cflib_wire_values,
    decode_setpoint,
    encode_setpoint,
    firmware_body_rates,
)

UPGRADE = ThrustCalibration("2026.04", 0.18)
RNG = np.random.default_rng(3)


def test_axes_and_signs_of_the_encoding():
    sp = encode_setpoint(0.3, (0.5, -0.25, 0.1), UPGRADE)
    assert sp.roll == pytest.approx(math.degrees(0.5))
    assert sp.pitch == pytest.approx(math.degrees(-0.25))
    assert sp.yawrate == pytest.approx(-math.degrees(0.1))


def test_hover_thrust_counts_follow_the_battery_compensated_map():
    # c = T / (4 THRUST_MAX) * 65535 with T = 0.034 kg * 9.81 m/s^2
    assert UPGRADE.counts(0.034 * 9.81) == round(0.33354 / 0.72 * 65535)
    assert ThrustCalibration("2026.04", 0.12).counts(0.2) == round(0.2 / 0.48 * 65535)


def test_thrust_is_clamped_and_non_finite_input_rejected():
    assert UPGRADE.counts(10.0) == FIRMWARE_THRUST_MAX_COUNTS
    assert UPGRADE.counts(-1.0) == 0
    with pytest.raises(ValueError):
        UPGRADE.counts(float("nan"))
    with pytest.raises(ValueError):
        encode_setpoint(0.3, (float("inf"), 0.0, 0.0), UPGRADE)
    with pytest.raises(ValueError):
        ThrustCalibration("2026.04", 0.0)


@pytest.mark.parametrize("compensated", [True, False])
def test_round_trip_through_the_firmware_inverse(compensated):
    cal = ThrustCalibration("2026.04" if compensated else "2021.06", 0.18, compensated)
    for _ in range(200):
        thrust = RNG.uniform(0.02, 0.62)  # below the 60000-count clamp for both maps
        rates = tuple(RNG.normal(scale=3.0, size=3))
        got_thrust, got_rates = decode_setpoint(encode_setpoint(thrust, rates, cal), cal)
        # one count is at most 0.72 N / 65535 (steeper for the quadratic curve near zero)
        assert got_thrust == pytest.approx(thrust, abs=4e-5)
        np.testing.assert_allclose(got_rates, rates, rtol=1e-12, atol=1e-12)


def test_the_firmware_ignores_thrust_below_1000_counts_and_clamps_at_60000():
    assert UPGRADE.newtons(999) == 0.0
    assert UPGRADE.newtons(1000) > 0.0
    assert UPGRADE.newtons(65535) == UPGRADE.newtons(60000)


def test_uncompensated_curve_differs_from_the_linear_map():
    old = ThrustCalibration("2021.06", 0.18, battery_compensated=False)
    assert old.newtons(30000) < UPGRADE.newtons(30000)
    assert old.motor_fraction(1.0) == pytest.approx(1.0)
    assert old.motor_fraction(0.0) == 0.0


class _Capture:
    def __init__(self):
        self.packets = []

    def send_packet(self, pk):
        self.packets.append(pk)


def test_wire_values_match_what_cflib_packs():
    cf = _Capture()
    sp = encode_setpoint(0.3, (0.4, 0.2, -0.3), UPGRADE)
    Commander(cf).send_setpoint(sp.roll, sp.pitch, sp.yawrate, sp.thrust)
    roll, pitch, yawrate, thrust = struct.unpack("<fffH", bytes(cf.packets[0].data))
    expected = cflib_wire_values(sp)
    np.testing.assert_allclose((roll, pitch, yawrate), expected[:3], rtol=1e-6)
    assert thrust == expected[3]
    # what the firmware makes of those wire values: the commanded body rates again
    np.testing.assert_allclose(
        firmware_body_rates((roll, pitch, yawrate, thrust)), (0.4, 0.2, -0.3), rtol=1e-6
    )


def test_setpoint_is_a_frozen_record():
    sp = Setpoint(1.0, 2.0, 3.0, 4)
    with pytest.raises(AttributeError):
        sp.roll = 0.0
