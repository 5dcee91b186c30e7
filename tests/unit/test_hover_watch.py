"""The hover-thrust watch: a commanded hover far from what should hold the vehicle (a thrust
calibration that does not match the firmware) warns, then lands that vehicle alone."""

import dataclasses
import math

import numpy as np
import pytest

from groundstation.safety import hover_watch, rules
from tests.unit.test_rules import SUP, fresh, healthy, judge
from tests.unit.test_rules_team import link

G = 9.81
MASS = 0.034
WEIGHT = MASS * G
LIMITS = SUP.hover_thrust


def fly(ratio_of_t, t0=10.0, seconds=4.0, a_model_z=0.0, memory=None, vehicle="cf2"):
    """The memory after LinkStats at 10 Hz commanding ratio_of_t(t) x (m g - m a_model_z);
    the states are renewed at each sample (cf2 in the shipped stack is under cf1)."""
    mem = memory if memory is not None else healthy(t0)
    mem = hover_watch.remember_model(mem, vehicle, a_model_z)
    for t in np.arange(t0, t0 + seconds + 1e-9, 0.1):
        mem = fresh(mem, t)
        thrust = ratio_of_t(t) * MASS * (G - a_model_z)
        mem = hover_watch.remember_thrust(mem, link(vehicle, t, thrust_n=thrust), t, SUP, MASS, G)
    return mem, t


def test_a_right_calibration_is_quiet_and_a_wrong_one_warns_then_lands_that_vehicle():
    modelled = -4.0  # the downwash cf2 flies under, as its controller models it [m/s^2]
    mem, t = fly(lambda t: 1.0 + 0.15 * math.sin(3.0 * t), a_model_z=modelled)
    assert judge(mem, t).actions == ("ok", "ok", "ok")
    mem, t = fly(lambda t: 1.5, seconds=1.0, a_model_z=modelled)
    j = judge(mem, t)
    assert j.actions == ("ok", "warn", "ok"), j.reasons
    assert "hover thrust 1.50 x what should hold it for 1.0 s" in " ".join(j.reasons)
    mem, t = fly(lambda t: 1.5, seconds=1.0 + LIMITS.persist_s, a_model_z=modelled)
    j = judge(mem, t)
    assert j.actions == ("ok", "land", "ok"), j.reasons
    assert "cf2: hover thrust 1.50 x" in " ".join(j.reasons)
    assert "vehicles.cf2.thrust" in " ".join(j.reasons)


def test_a_sag_the_other_way_trips_too_and_a_short_excursion_does_not():
    mem, t = fly(lambda t: 0.67, seconds=1.0 + LIMITS.persist_s, a_model_z=-1.0)
    assert judge(mem, t).actions[1] == "land"
    mem, t = fly(lambda t: 1.6 if t < 10.5 else 1.0, seconds=4.0, a_model_z=-1.0)
    assert judge(mem, t).actions == ("ok", "ok", "ok")


def test_an_unmodelled_downwash_is_no_evidence_and_the_floor_resets_the_watch():
    # cf2 under cf1 with a controller that models nothing: its 1.5 x is the downwash
    mem, t = fly(lambda t: 1.5, seconds=1.0 + LIMITS.persist_s, a_model_z=0.0)
    assert "cf2" not in mem.hover and judge(mem, t).actions == ("ok", "ok", "ok")
    # cf1 on top, alone in its column: the same ratio is a calibration error
    mem, t = fly(lambda t: 1.5, seconds=1.0 + LIMITS.persist_s, vehicle="cf1")
    assert judge(mem, t).actions == ("land", "ok", "ok")
    w = hover_watch.watch(mem.hover["cf1"], 0.1 * WEIGHT, WEIGHT, t + 0.1, LIMITS)
    assert w == hover_watch.HoverWatch(), "on the floor, cut or landing: no hover to judge"


def test_the_action_is_configurable():
    sup = dataclasses.replace(SUP, actions=dataclasses.replace(SUP.actions, hover_thrust="warn"))
    mem, t = fly(lambda t: 1.5, seconds=1.0 + LIMITS.persist_s, vehicle="cf1")
    assert rules.judge(sup, rules.Team(("cf1", "cf2", "cf3")), mem, t).actions[0] == "warn"


@pytest.mark.parametrize("build, trips", [("thrust_upgrade_kit", False), ("cf21_plus", True)])
def test_closed_loop_a_plant_built_for_another_thrust_constant_trips_the_watch(
    tmp_path, build, trips
):
    """The in-process simulator, ground calibrated for 0.18 N per motor: the commanded
    thrust of its flight (10 Hz, as LinkStats carries it) through the watch."""
    from groundstation.config import load_config
    from groundstation.sim import simulate
    from models.flightlog import read_flight_log

    cfg = load_config("config/single.toml")
    fw = dataclasses.replace(cfg.plant.firmware, build=build)
    cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, firmware=fw))
    result = simulate(cfg, log_dir=tmp_path)
    log = read_flight_log(next(p for p in tmp_path.rglob("meta.json")).parent)
    t, u = log.commands("cf1")
    w, tripped = hover_watch.HoverWatch(), []
    for i in range(0, len(t), max(int(0.1 * cfg.radios["radio_a"].command_rate_hz), 1)):
        w = hover_watch.watch(w, u[i, 0], WEIGHT, t[i], LIMITS)
        if math.isfinite(w.far_since_s) and w.t_s - w.far_since_s >= LIMITS.persist_s:
            tripped.append(t[i])
    assert bool(tripped) == trips, (build, tripped[:3])
    # the L1 controller flies both well: only the thrust shows the wrong calibration
    assert result.vehicles["cf1"].tracking.rmse_m < 0.05
