"""Composition checks before flight: KNODE models, reachable plans, solver budgets."""

from dataclasses import replace
from pathlib import Path

import pytest

from groundstation import compose
from groundstation.config import load_config

CONFIG = load_config("config/two_stack.toml")


def with_variant(cfg, variant, **controller):
    return replace(
        cfg,
        controllers={
            k: replace(v, variant=variant, **controller) for k, v in cfg.controllers.items()
        },
    )


def test_a_rate_the_solver_cannot_meet_is_refused_before_flight():
    cfg = with_variant(CONFIG, "mpc", horizon_steps=60)
    ctrl = compose.build_controller(cfg, "cf1", compile_code=False)
    with pytest.raises(compose.SetupError, match="command period"):
        compose.check_solver_budget(ctrl, period_s=0.001, trials=12)


def test_a_rate_the_solver_meets_passes():
    cfg = with_variant(CONFIG, "mpc")
    ctrl = compose.build_controller(cfg, "cf1")
    p95 = compose.check_solver_budget(ctrl, compose.command_period_s(cfg, "cf1"), trials=40)
    assert 0.0 < p95 < 1e3 * compose.command_period_s(cfg, "cf1")


def test_a_knode_variant_without_its_model_file_is_a_setup_error(tmp_path):
    cfg = with_variant(CONFIG, "knode_dw_mpc", knode_model=str(tmp_path / "absent"))
    with pytest.raises(compose.SetupError, match="needs a KNODE-DW model"):
        compose.residual_for(cfg, "cf1")


def test_an_unknown_controller_name_is_a_config_error(tmp_path):
    from groundstation.config import ConfigError

    text = Path("config/single.toml").read_text().replace('variant = "l1_mpc"', 'variant = "pid"')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="variant"):
        load_config(path)
