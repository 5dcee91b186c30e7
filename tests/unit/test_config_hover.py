"""Stacks of N at config load: the thrust each vehicle needs under the summed downwash of the
vehicles above it, the tightest spacing that hovers, and the shipped five-stacks."""

from pathlib import Path

import numpy as np
import pytest

from groundstation.config import load_config
from groundstation.config.hover import hover_thrust_n, tightest_istack_spacing
from models import params
from models.downwash import pair_force_np

CONFIG = Path(__file__).resolve().parents[2] / "config"
G = params.environment().gravity_m_s2
DW = params.downwash("controller")


def test_hover_thrust_sums_the_downwash_of_every_vehicle_above():
    stack = np.array([[0.0, 0.0, 1.0 + 0.25 * k] for k in (3, 2, 1, 0)])
    need = hover_thrust_n(stack, [0.034] * 4, [DW] * 4, G)
    level, still = np.eye(3), np.zeros(3)
    above = sum(pair_force_np(stack[3], still, stack[k], level, DW)[2] for k in range(3))
    assert need[0] == pytest.approx(0.034 * G)  # the top one carries its weight alone
    assert need[3] == pytest.approx(0.034 * G - above)
    assert need[3] > need[2] > need[1] > need[0]


def test_tightest_spacing_of_a_five_stack_leaves_the_margin_and_no_more():
    spacing = tightest_istack_spacing(5, 0.034, 0.62, 1.0, DW, G)
    assert 0.25 < spacing < 0.30
    for d, fits in ((spacing + 1e-3, True), (spacing - 5e-3, False)):
        stack = np.array([[0.0, 0.0, d * k] for k in range(5)])
        need = hover_thrust_n(stack, [0.034] * 5, [DW] * 5, G, 1.0)
        assert bool(np.all(need <= 0.62)) is fits
    # the paper's three-stack at 0.2 m hovers with the same margin
    assert tightest_istack_spacing(3, 0.034, 0.62, 1.0, DW, G) < 0.2


@pytest.mark.parametrize("name", ["five_istack", "five_vstack"])
def test_shipped_five_stacks_sit_within_a_centimetre_of_their_tightest_spacing(name):
    cfg = load_config(CONFIG / f"{name}.toml")
    assert len(cfg.vehicles) == 5
    assert sorted(len(r.vehicles) for r in cfg.radios.values()) == [1, 2, 2]
    assert all(c.max_neighbours >= 4 for c in cfg.controllers.values())
    slots = np.array([cfg.start_position(v) for v in cfg.vehicle_names])
    masses = [0.034] * 5
    need = hover_thrust_n(slots, masses, [DW] * 5, G, cfg.formation.thrust_margin_m_s2)
    assert np.all(need <= 0.62)
    squeezed = slots.copy()
    squeezed[:, 2] = slots[:, 2].mean() + (slots[:, 2] - slots[:, 2].mean()) * (1 - 0.01 / 0.23)
    need = hover_thrust_n(squeezed, masses, [DW] * 5, G, cfg.formation.thrust_margin_m_s2)
    assert np.any(need > 0.62)
