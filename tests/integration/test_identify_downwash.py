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
