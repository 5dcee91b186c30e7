"""The training flights' setups are valid and fly the paper's scenarios."""

import numpy as np
import pytest

from groundstation.config import load_config
from tools.record_training import FLIGHTS, SPEED_M_S, flight_config_text


@pytest.mark.parametrize("separation", [0.2, 0.3, 0.4])
def test_static_top_flies_the_lower_vehicle_beneath_a_hovering_top(tmp_path, separation):
    path = tmp_path / "c.toml"
    path.write_text(flight_config_text("static_top", separation, seed=0))
    cfg = load_config(path)
    top0, top1 = np.array(cfg.start_position("top")), np.array(cfg.end_position("top"))
    low0, low1 = np.array(cfg.start_position("low")), np.array(cfg.end_position("low"))
    np.testing.assert_allclose(top0, top1)  # hovers
    assert top0[2] - low0[2] == pytest.approx(separation)
    mid = 0.5 * (low0 + low1)
    np.testing.assert_allclose(mid[:2], top0[:2])  # passes directly beneath half-way
    assert cfg.trajectory.speed_m_s == SPEED_M_S
    assert {c.variant for c in cfg.controllers.values()} == {"mpc"}


def test_stacked_moves_both_together(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(flight_config_text("stacked", 0.3, seed=0))
    cfg = load_config(path)
    move_top = np.subtract(cfg.end_position("top"), cfg.start_position("top"))
    move_low = np.subtract(cfg.end_position("low"), cfg.start_position("low"))
    np.testing.assert_allclose(move_top, move_low)
    np.testing.assert_allclose(np.subtract(cfg.start_position("top"), cfg.start_position("low")),
                               [0, 0, 0.3])  # fmt: skip


def test_the_splits_follow_the_paper_and_hold_out_0_2_m():
    seps = {split: {sep for _, sep, _ in flights} for split, flights in FLIGHTS.items()}
    assert seps["train"] == {0.3, 0.4}
    assert 0.2 in seps["test"] and 0.2 not in seps["train"] | seps["validation"]
    seeds = {split: {seed for *_, seed in flights} for split, flights in FLIGHTS.items()}
    assert not seeds["train"] & seeds["test"]
