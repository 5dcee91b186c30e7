"""The plant's per-trial draws: reproducible by seed, inside their ranges, flown by the plant,
and never seen by the controllers."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from groundstation import compose
from groundstation.config import load_config
from groundstation.control.settings import NOMINAL_MOTOR_LAG_S, L1Settings
from models import params
from models.plant.plant import Plant
from models.plant.settings import PlantSettings
from models.plant.uncertainty import UncertaintySettings, draw
from models.plant.vehicle import VehicleSpec
from tools.knode.dataset import default_actuator

VP = params.crazyflie()
DRAG = PlantSettings().body_drag.linear_n_per_m_s
ON = UncertaintySettings(enabled=True)
SINGLE = Path(__file__).resolve().parents[2] / "config" / "single.toml"


def test_draws_are_reproducible_by_seed_and_differ_between_seeds():
    a = draw(ON, 7, [VP, VP], DRAG)
    assert a == draw(ON, 7, [VP, VP], DRAG)
    assert a != draw(ON, 8, [VP, VP], DRAG)
    assert a.vehicles[0] != a.vehicles[1]  # each vehicle its own


def test_disabled_is_the_nominal_plant():
    d = draw(UncertaintySettings(), 7, [VP], DRAG)
    v = d.vehicles[0]
    assert (v.mass_kg, v.motor_time_constant_s) == (VP.mass_kg, VP.motor_time_constant_s)
    assert v.thrust_gain == (1.0,) * 4 and v.body_drag == DRAG
    assert (d.downwash_drag_scale, d.downwash_spread_scale) == (1.0, 1.0)


def test_draws_stay_in_their_ranges_and_fill_them():
    s = ON
    draws = [draw(s, seed, [VP], DRAG) for seed in range(300)]
    mass = np.array([d.vehicles[0].mass_kg for d in draws]) / VP.mass_kg
    tau = np.array([d.vehicles[0].motor_time_constant_s for d in draws])
    gain = np.array([d.vehicles[0].thrust_gain for d in draws])
    drag = np.array([d.vehicles[0].body_drag for d in draws]) / np.array(DRAG)
    dw = np.array([(d.downwash_drag_scale, d.downwash_spread_scale) for d in draws])
    k = s.motor_time_constant_factor
    lo_g = (1 - s.thrust_constant_rel) * (1 - s.motor_spread_rel)
    hi_g = (1 + s.thrust_constant_rel) * (1 + s.motor_spread_rel)
    for values, lo, hi in [
        (mass, 1 - s.mass_rel, 1 + s.mass_rel),
        (tau, VP.motor_time_constant_s / k, VP.motor_time_constant_s * k),
        (gain, lo_g, hi_g),
        (drag, 1 - s.body_drag_rel, 1 + s.body_drag_rel),
        (dw, 1 - s.downwash_rel, 1 + s.downwash_rel),
    ]:
        assert values.min() >= lo and values.max() <= hi
        span = hi - lo
        assert values.min() < lo + 0.1 * span and values.max() > hi - 0.1 * span


def test_the_plant_flies_its_draw():
    specs = [VehicleSpec("cf1", VP, None, (0.0, 0.0, 1.0))]
    climbs = {}
    for seed in range(4):
        settings = PlantSettings(backend="vm", seed=seed, uncertainty=ON)
        plant = Plant(settings, specs)
        true = plant.draw.vehicles[0]
        assert plant.vehicles[0].params.mass_kg == true.mass_kg
        assert plant.nominal_vehicles[0].params == VP
        state = plant.initial_state(airborne=True)
        state, _ = plant.step(state, {}, 0.3)  # the hover command of the drawn mass
        climbs[seed] = (float(np.mean(true.thrust_gain)), float(plant.true_states(state)[0, 5]))
    for gain, vz in climbs.values():  # the firmware's map is nominal: a strong motor climbs
        assert math.copysign(1.0, vz) == math.copysign(1.0, gain - 1.0)


def test_controllers_never_read_the_plant(monkeypatch):
    config = load_config(SINGLE)
    on = dataclasses.replace(config.plant, uncertainty=ON)
    config = dataclasses.replace(config, plant=on)
    compose._controller.cache_clear()
    before = compose.build_controller(config, "cf1", compile_code=False)
    plants = [compose.build_plant(config, seed=s) for s in (1, 2)]
    assert plants[0].draw != plants[1].draw
    assert plants[0].vehicles[0].params.mass_kg != config.vehicles["cf1"].mass_kg
    # the plant's vehicle file says something else: the ground's nominal values stay
    heavy = dataclasses.replace(VP, mass_kg=0.05, motor_time_constant_s=0.12)
    monkeypatch.setattr(params, "crazyflie", lambda: heavy)
    compose._controller.cache_clear()
    after = compose.build_controller(config, "cf1", compile_code=False)
    compose._controller.cache_clear()
    assert (
        compose.build_plant(config, seed=1).nominal_vehicles[0].params.motor_time_constant_s == 0.12
    )
    assert after.settings == before.settings and after.mass == before.mass
    assert after.mass == config.vehicles["cf1"].mass_kg
    assert after.settings.l1.thrust_lag_s == L1Settings().thrust_lag_s
    assert default_actuator().motor_time_constant_s == NOMINAL_MOTOR_LAG_S


@pytest.mark.parametrize("key", ["mass_rel", "body_drag_rel", "motor_time_constant_factor"])
def test_bad_ranges_name_their_key(key):
    from models.schema import ConfigError, build

    with pytest.raises(ConfigError) as err:
        build(PlantSettings, {"uncertainty": {key: -1.0}}, "flight.toml", "plant")
    assert err.value.key == f"plant.uncertainty.{key}"
