"""Fit the DW constants on a short simulated flight of the truth plant (the KNODE-DW stacked
scenario, 0.3 m, through the closed loop of groundstation.sim) from its mocap states: the
truth constants (models/params/downwash.toml [truth]) lie within the 95 % intervals, and the
fit explains most of the residual acceleration. The default plant draws nothing
(``[plant.uncertainty] enabled = false``), so its constants are the truth set's; checked
first, since with draws the known constants would be the seed's."""

import json

from groundstation.config import load_config
from groundstation.sim import simulate
from models import params
from tools import identify_downwash
from tools.record_training import flight_config_text


def test_the_fit_of_a_simulated_truth_flight_brackets_the_truth_constants(tmp_path, capsys):
    directory = tmp_path / "stacked_0.30_s0"
    directory.mkdir()
    (directory / "config.toml").write_text(flight_config_text("stacked", 0.3, 0))
    config = load_config(directory / "config.toml")
    assert not config.plant.uncertainty.enabled and config.plant.downwash_set == "truth"
    assert config.plant.downwash.model == "dw"
    simulate(config, seed=0, log_dir=directory)

    assert identify_downwash.main([str(directory), "--compare", "truth", "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    result = json.loads(out[-1])
    truth = params.downwash("truth").drag
    for name, value in (("drag_coefficient", truth.drag_coefficient), ("spread", truth.spread)):
        lo, hi = result["interval95"][name]
        assert lo <= value <= hi, "\n".join(out)
        assert hi - lo < 0.5 * value, "\n".join(out)  # the flight does fix the constants
    assert result["samples"] > 150
    assert result["explained"] > 0.8, "\n".join(out)
    assert result["rms_m_s2"]["fit"] < result["rms_m_s2"]["start"]


def _fly(tmp_path, scenario: str, separation_m: float, seed: int = 0):
    directory = tmp_path / f"{scenario}_{separation_m:.2f}_s{seed}"
    directory.mkdir()
    (directory / "config.toml").write_text(flight_config_text(scenario, separation_m, seed))
    simulate(load_config(directory / "config.toml"), seed=seed, log_dir=directory)
    return str(directory)


def _fit(capsys, directories, *options) -> dict:
    argv = [*directories, "--free", "c_d,s,z0", "--compare", "truth", "--json", *options]
    assert identify_downwash.main(argv) == 0
    out = capsys.readouterr().out.strip().splitlines()
    return json.loads(out[-1]) | {"table": "\n".join(out)}


def test_the_axial_flights_make_the_jets_origin_identifiable(tmp_path, capsys):
    """z0 (the jet's virtual origin) from the lower vehicle flying up and down through the
    jet (tools.record_training's axial split): with those flights the truth C_D, S and z0 lie
    in the 95 % intervals, and z0's interval is less than half as wide as from the stacked
    traverse alone, at one height and nearly no axial velocity (the control). Fitted on mocap
    with the command latency plus the ground's mocap velocity lag (about 12 ms, the 20 Hz
    filter and the backward difference: docs/identify.md), which the fast axial flights need."""
    from tools.record_training import AXIAL_FLIGHTS

    stacked = _fly(tmp_path, "stacked", 0.3)
    axial = [_fly(tmp_path, s, sep, seed) for s, sep, seed in AXIAL_FLIGHTS["axial"] if seed == 0]
    latency = ["--latency-s", "0.022"]
    both = _fit(capsys, [stacked, *axial], *latency)
    alone = _fit(capsys, [stacked], *latency)
    truth = params.downwash("truth")
    for name, value in (("drag_coefficient", truth.drag.drag_coefficient),
                        ("spread", truth.drag.spread), ("z0", truth.jet.z0)):  # fmt: skip
        lo, hi = both["interval95"][name]
        assert lo <= value <= hi, both["table"]
    width = {r["interval95"]["z0"][1] - r["interval95"]["z0"][0]: r for r in (both, alone)}
    narrow, wide = sorted(width)
    assert width[narrow] is both and wide > 2.0 * narrow, both["table"] + "\n" + alone["table"]
