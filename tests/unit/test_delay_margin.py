"""tools.delay_margin's setup and margin (the sweep itself is a benchmark, not a test)."""

import math

from groundstation.config import load_config
from tools.delay_margin import DEFAULT_CONFIG, margin, with_latency


def test_the_margin_ends_at_the_first_latency_out_of_the_factor():
    assert margin([4, 15, 30, 45], [0.010, 0.015, 0.030, 0.015]) == 15
    assert margin([4, 15, 30], [0.010, 0.019, math.inf]) == 15
    assert margin([4, 15], [0.010, math.nan]) == 4


def test_the_plant_gets_the_latency_and_the_controller_knows_it_only_when_modelled():
    cfg = load_config(DEFAULT_CONFIG)
    kept = with_latency(cfg, 0.03, "l1_dw_mpc", modelled=False)
    told = with_latency(cfg, 0.03, "l1_dw_mpc", modelled=True)
    assert kept.plant.radio.latency_s == told.plant.radio.latency_s == 0.03
    for v in cfg.vehicle_names:
        assert kept.controller_for(v).variant == told.controller_for(v).variant == "l1_dw_mpc"
        assert kept.controller_for(v).actuation_delay_s == cfg.controller_for(v).actuation_delay_s
        assert told.controller_for(v).actuation_delay_s == 0.03
