"""Separation constraints in the MPC, closed loop in the simulator (the per-tick loop the
runtime drives): vehicles commanded through each other keep the configured ellipsoid apart
with the constraint and break it without (the control run, so that the test can fail).

The realised closest approach may dip under the configured ellipsoid by what the plan cannot
see: the real-time iteration's one linearisation per tick, the neighbours' constant-velocity
prediction, mocap and radio delay and the plant's turbulence. ``KEPT`` bounds that dip (5 %
of the radii; measured 0.985-1.01 of them); each control run's bound is set under what it
measured and well under 1 (the simulator is deterministic: seeded, and solve times do not
advance its clock).
"""

from dataclasses import replace

import numpy as np
import pytest

from groundstation.campaign.scenarios import load_scenario
from groundstation.config import load_config
from groundstation.control.settings import SeparationSettings
from groundstation.sim import simulate

pytestmark = pytest.mark.slow
KEPT = 0.95  # closest approach with the constraint, in ellipsoid radii


def closest(result, sep: SeparationSettings) -> float:
    """Closest approach of any two vehicles over the flight, in ellipsoid radii."""
    names, out = list(result.vehicles), np.inf
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            d = result.traces[a]["position_m"] - result.traces[b]["position_m"]
            scaled = np.c_[d[:, :2] / sep.xy_m, d[:, 2] / sep.z_m]
            out = min(out, float(np.min(np.linalg.norm(scaled, axis=1))))
    return out


def without_separation(cfg):
    return replace(cfg, formation=replace(cfg.formation, mpc_separation=SeparationSettings()))


def flight(path: str):
    return load_scenario(path).config if "scenarios" in path else load_config(path)


def assert_clean(result):
    for name, v in result.vehicles.items():
        assert set(v.timing.statuses) == {"ok"}, (name, v.timing.statuses)
        assert not v.collided, name


@pytest.mark.parametrize(
    ("path", "broken"),
    [
        ("config/swap.toml", 0.5),  # measured 0.10: they collide
        ("config/scenarios/crossing_separation.toml", 0.7),  # 0.53: 0.10 m apart
        ("config/scenarios/pass_under_separation.toml", 0.9),  # 0.81: 0.20 m under the top
    ],
    ids=["swap", "crossing", "pass_under"],
)
def test_vehicles_commanded_through_each_other_keep_the_separation(path, broken):
    cfg = flight(path)
    sep = cfg.formation.mpc_separation
    assert sep.on
    on = simulate(cfg, seed=1)
    off = simulate(without_separation(cfg), seed=1)
    assert closest(off, sep) < broken  # the control: without the constraint they come closer
    assert closest(on, sep) >= KEPT
    assert_clean(on)


@pytest.mark.parametrize("name", ["crossing", "pass_under"])
def test_the_scenario_pairs_differ_only_in_the_constraint(name):
    plain = load_scenario(f"config/scenarios/{name}.toml").config
    sep = load_scenario(f"config/scenarios/{name}_separation.toml").config
    assert not plain.formation.mpc_separation.on
    assert without_separation(sep).formation == replace(plain.formation, name=sep.formation.name)
    assert sep.trajectory == plain.trajectory
