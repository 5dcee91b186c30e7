"""Stacks of five in the mock plant (beyond the paper, which flies three): the shipped
five-vehicle I-stack (slots 0.29 m apart, the tightest spacing at which the DW model lets
every vehicle hover with 1 m/s^2 in reserve: groundstation/config/hover.py) and V-stack fly
their traverse in formation and land apart. What holds the lower vehicles is the downwash of
every vehicle above them, summed in each controller's model: nominal MPC, which models none,
sags under it."""

from dataclasses import replace

import pytest

from groundstation.config import load_config
from groundstation.sim import simulate

VEHICLES = ("cf1", "cf2", "cf3", "cf4", "cf5")  # top to bottom


def flown(path, variant=None, seed=1):
    cfg = load_config(path)
    if variant is not None:
        ctrl = {k: replace(v, variant=variant) for k, v in cfg.controllers.items()}
        cfg = replace(cfg, controllers=ctrl)
    return simulate(cfg, seed=seed)


@pytest.fixture(scope="module")
def runs():
    return {
        "istack": flown("config/five_istack.toml"),
        "vstack": flown("config/five_vstack.toml"),
        "istack_mpc": flown("config/five_istack.toml", "mpc"),
    }


@pytest.mark.parametrize("stack", ["istack", "vstack"])
def test_a_stack_of_five_holds_its_slots_and_lands_apart(runs, stack):
    result = runs[stack]
    assert tuple(result.vehicles) == VEHICLES
    for name, v in result.vehicles.items():
        assert not v.collided, name
        assert v.tracking.rmse_m < 0.04 and v.tracking.z_max_m < 0.06, (name, v.tracking)
        assert min(v.min_separation_m.values()) > 0.18, (name, v.min_separation_m)
        assert result.traces[name]["position_m"][-1][2] < 0.05, name  # on the floor


def test_the_summed_downwash_is_what_holds_the_lower_vehicles(runs):
    modelled, nominal = runs["istack"].vehicles, runs["istack_mpc"].vehicles
    assert nominal["cf1"].tracking.z_max_m < 0.02  # nobody above the top: no difference
    for name in VEHICLES[2:]:  # under two or more jets
        assert modelled[name].tracking.z_max_m < 0.5 * nominal[name].tracking.z_max_m, name
