"""The LiPo model (models/plant/battery.py): sag with load, discharge, load compensation."""

import math

import numpy as np
import pytest

from models import params
from models.plant import battery as b
from models.plant.firmware_log import FirmwareLog
from models.plant.layout import Z
from models.plant.settings import FirmwareSettings

P = b.BatteryParams()
G = params.environment().gravity_m_s2
HOVER_N = 0.034 * G  # the paper's 34 g vehicle
BOTTOM_N = 1.6 * HOVER_N  # the bottom of a tight stack, in the others' downwash


def test_open_circuit_voltage_follows_the_firmware_curve_and_inverts():
    assert b.open_circuit_v(0.0) == 3.00 and b.open_circuit_v(0.1) == pytest.approx(3.78)
    assert b.open_circuit_v(0.9) == pytest.approx(4.10) and b.open_circuit_v(1.0) == 4.20
    assert b.open_circuit_v(-1.0) == 3.00 and b.open_circuit_v(2.0) == 4.20
    for soc in (0.0, 0.05, 0.33, 0.5, 0.97, 1.0):
        assert b.soc_of(b.open_circuit_v(soc)) == pytest.approx(soc)


def test_the_terminal_voltage_sags_more_under_more_thrust():
    full = b.BatteryState(soc=0.8)
    idle, hover, bottom = (b.reading(full, t) for t in (0.0, HOVER_N, BOTTOM_N))
    assert idle.open_circuit_v == hover.open_circuit_v == bottom.open_circuit_v
    assert idle.terminal_v > hover.terminal_v > bottom.terminal_v
    assert 2.0 < hover.current_a < 4.0  # a hovering Crazyflie draws a few amperes
    # power goes with T^1.5: the bottom vehicle draws about twice the hover current
    assert bottom.current_a / hover.current_a == pytest.approx(1.6**1.5, rel=0.1)
    sag = bottom.open_circuit_v - bottom.terminal_v
    assert sag == pytest.approx(bottom.current_a * P.internal_resistance_ohm)
    assert 0.4 < sag < 0.9


def test_a_lone_27_g_vehicle_hovers_about_the_datasheets_7_minutes():
    state, t, dt = b.BatteryState(), 0.0, 1.0
    while state.soc > 0.0 and t < 3600.0:
        state = b.step(state, 0.027 * G, dt)
        t += dt
    assert 6.0 * 60 < t < 8.0 * 60
    assert state.drawn_ah == pytest.approx(P.capacity_ah, rel=0.01)


def test_step_draws_charge_and_a_zero_step_changes_nothing():
    s0 = b.BatteryState(soc=0.5)
    assert b.step(s0, HOVER_N, 0.0) is s0
    s1 = b.step(s0, HOVER_N, 10.0)
    s2 = b.step(s0, BOTTOM_N, 10.0)
    assert s0.soc > s1.soc > s2.soc
    assert b.step(b.BatteryState(soc=1e-6), BOTTOM_N, 60.0).soc == 0.0


def test_load_compensation_recovers_the_open_circuit_voltage():
    for soc in (0.2, 0.6, 0.95):
        for thrust in (0.0, HOVER_N, BOTTOM_N):
            r = b.reading(b.BatteryState(soc=soc), thrust)
            assert b.open_circuit_estimate_v(r.terminal_v, thrust) == pytest.approx(
                r.open_circuit_v, abs=1e-9
            )


def test_the_bottom_vehicle_would_trip_an_uncompensated_threshold():
    r = b.reading(b.BatteryState(soc=b.soc_of(3.95)), BOTTOM_N)  # plenty left
    assert r.terminal_v < 3.7  # Crazyswarm2's critical level, read raw
    assert b.open_circuit_estimate_v(r.terminal_v, BOTTOM_N) == pytest.approx(3.95)


def test_unknown_thrust_means_no_compensation():
    assert b.open_circuit_estimate_v(3.6, math.nan) == 3.6


def test_an_overloaded_cell_collapses_to_half_its_voltage():
    weak = b.BatteryParams(internal_resistance_ohm=2.0)
    r = b.reading(b.BatteryState(soc=0.5), BOTTOM_N, weak)
    assert r.terminal_v == pytest.approx(0.5 * (r.open_circuit_v - 2.0 * weak.idle_current_a))


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError):
        b.BatteryParams(capacity_ah=0.0)
    with pytest.raises(ValueError):
        b.BatteryParams(ocv_table_v=(4.2, 3.0))


def firmware_row(thrust_n: float) -> np.ndarray:
    """A plant Z row at rest, level, its four rotors sharing ``thrust_n``."""
    z = np.zeros(Z.width)
    z[Z["x"]][9] = 1.0
    z[Z["motor_n"]] = thrust_n / 4.0
    return z


def test_the_plants_battery_log_sags_with_the_load_and_over_a_flight():
    fw = FirmwareSettings(battery_v=4.0)
    log = FirmwareLog(2, fw)
    idle = log.values(firmware_row(0.0), 0, 0.0)
    assert idle["pm.vbat"] == pytest.approx(4.0 - fw.battery_resistance_ohm * P.idle_current_a,
                                            abs=0.01)  # fmt: skip
    lone = log.values(firmware_row(HOVER_N), 1, 0.0)["pm.vbat"]
    bottom = log.values(firmware_row(BOTTOM_N), 0, 0.0)["pm.vbat"]
    assert bottom < lone < idle["pm.vbat"]
    volts = [log.values(firmware_row(BOTTOM_N), 0, t)["pm.vbat"] for t in np.arange(0.0, 60.0, 0.5)]
    assert np.all(np.diff(volts) <= 0.0) and volts[0] - volts[-1] > 0.01
    assert log.values(firmware_row(BOTTOM_N), 0, 60.0)["pm.batteryLevel"] < idle["pm.batteryLevel"]
