"""The supervisor on a stack of five: every pair is judged for separation, and a cut vehicle
lands the whole column below it, whatever the team's size."""

import itertools
from types import SimpleNamespace

import pytest

from groundstation.config import load_config
from groundstation.safety.actions import Finding, resolve
from groundstation.safety.rules_vehicle import separation

CFG = load_config("config/five_istack.toml")
SUP = CFG.supervisor
VEHICLES = CFG.vehicle_names
SLOTS = {v: CFG.start_position(v) for v in VEHICLES}


def memory(positions):
    return SimpleNamespace(states={v: SimpleNamespace(position_m=p) for v, p in positions.items()})


def test_the_five_stack_in_its_slots_trips_no_separation():
    assert len(VEHICLES) == 5
    assert separation(SUP, VEHICLES, memory(SLOTS), 10.0) == []


@pytest.mark.parametrize("pair", list(itertools.combinations(VEHICLES, 2)))
def test_every_pair_of_the_five_is_judged(pair):
    a, b = pair
    positions = dict(SLOTS)
    x, y, z = positions[a]
    positions[b] = (x + 0.05, y, z - 0.05)  # inside a's ellipsoid, clear of the others' slots
    found = separation(SUP, VEHICLES, memory(positions), 10.0)
    assert [f.vehicles for f in found] == [pair]
    assert found[0].action == SUP.actions.separation


def test_a_cut_vehicle_lands_every_vehicle_of_the_column_below_it():
    res = resolve(
        [Finding("tumble", "cut", "cf2 tumbling", ("cf2",))], VEHICLES, SLOTS, SUP.downwash_radius_m
    )
    assert res.actions == {"cf1": "ok", "cf2": "cut", "cf3": "evade", "cf4": "evade",
                           "cf5": "evade"}  # fmt: skip
