"""PlantSettings load from a TOML table with models.schema and reject bad values."""

import dataclasses

import pytest

from drivers.radio.setpoint import ThrustCalibration
from models import params
from models.plant.plant import Plant
from models.plant.settings import PlantSettings
from models.plant.vehicle import VehicleSpec
from models.schema import ConfigError, build


def test_every_field_has_a_default_and_nested_tables_build():
    assert PlantSettings() == build(PlantSettings, {}, "plant.toml")
    got = build(
        PlantSettings,
        {
            "seed": 3,
            "motors": {"time_constant_s": 0.03},
            "turbulence": {"intensity": 0.4, "correlation_time_s": 0.1},
            "firmware": {"rate_controller": {"kp_1_s": [150.0, 150.0, 10.0]}},
            "mocap": {"dropout_probability": 0.05},
            "radio": {"loss_probability": 0.1},
        },
        "plant.toml",
    )
    assert got.seed == 3 and got.motors.time_constant_s == 0.03
    assert got.turbulence.intensity == 0.4 and got.firmware.rate_controller.kp_1_s == (150, 150, 10)
    assert got.mocap.dropout_probability == 0.05 and got.radio.loss_probability == 0.1
    assert PlantSettings().motors.time_constant_s is None  # keep the vehicle's own


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"physics_rate_hz": 10.0}, "plant.physics_rate_hz"),
        ({"turbulence": {"intensity": -0.1}}, "plant.turbulence.intensity"),
        ({"mocap": {"dropout_probability": 1.5}}, "plant.mocap.dropout_probability"),
        ({"radio": {"latency": 0.01}}, "plant.radio.latency"),
        (
            {"firmware": {"rate_controller": {"kd": [1.0, 2.0]}}},
            "plant.firmware.rate_controller.kd",
        ),
        ({"backend": "gpu"}, "plant.backend"),
        ({"downwash_set": "measured"}, "plant.downwash_set"),
    ],
)
def test_bad_values_name_their_key(table, key):
    with pytest.raises(ConfigError) as err:
        build(PlantSettings, table, "flight.toml", "plant")
    assert err.value.key == key


def test_rates_that_do_not_divide_the_physics_rate_are_refused():
    spec = VehicleSpec("cf1", params.crazyflie(), ThrustCalibration("2026.04", 0.18))
    bad = dataclasses.replace(PlantSettings(backend="vm"), aero_rate_hz=300.0)
    with pytest.raises(ValueError, match="300"):
        Plant(bad, [spec])
    with pytest.raises(ValueError, match="unique"):
        Plant(PlantSettings(backend="vm"), [spec, spec])
    with pytest.raises(ValueError, match="floor"):
        Plant(
            PlantSettings(backend="vm"),
            [dataclasses.replace(spec, initial_position_m=(0, 0, -0.1))],
        )


def test_auto_backend_falls_back_to_the_virtual_machine_when_compiling_fails(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    spec = VehicleSpec("cf1", params.crazyflie(), ThrustCalibration("2026.04", 0.18))
    assert Plant(PlantSettings(backend="auto"), [spec]).backend == "vm"
    with pytest.raises(Exception, match="false|returned non-zero"):
        Plant(PlantSettings(backend="jit"), [spec])
    monkeypatch.setenv("CC", "no-such-compiler-here")
    assert Plant(PlantSettings(backend="auto"), [spec]).backend == "vm"
