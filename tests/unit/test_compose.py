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
    fast = replace(
        CONFIG,
        radios={
            k: replace(r, command_rate_hz=1000.0, capacity_packets_s=5000)
            for k, r in CONFIG.radios.items()
        },
    )
    fast = with_variant(fast, "mpc", horizon_steps=60)
    ctrl = {"cf1": compose.build_controller(fast, "cf1", compile_code=False)}
    with pytest.raises(compose.SetupError, match="budget"):
        compose.check_solver_budget(fast, ctrl, trials=12)


def test_a_rate_the_solver_meets_passes():
    cfg = with_variant(CONFIG, "mpc")
    ctrl = {"cf1": compose.build_controller(cfg, "cf1")}
    measured = compose.check_solver_budget(cfg, ctrl, trials=40)
    assert 0.0 < measured["cf1"] < compose.solver_budget_ms(cfg, "cf1")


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
