"""python -m tools.identify_downwash: a fit of synthetic flights (the DW model's truth set)
writes a table a config can load and ends with one JSON line; bad input (an empty directory,
a directory that is not a flight log, logs without downwash samples) is one line on stderr
and exit status 2."""

import json

import numpy as np
import pytest

from models import params
from models.downwash_table import apply_table, load_table
from models.flightlog import FlightLogWriter, flight_meta
from tools import identify_downwash
from tools.knode.synthetic import synthesise_flight


@pytest.fixture(scope="module")
def synthetic_flights(tmp_path_factory):
    root = tmp_path_factory.mktemp("flights")
    return [
        synthesise_flight(
            root / f"{scenario}_{sep}", scenario, sep, duration_s=4.0, seed=k, noise_m_s=0.002
        )  # fmt: skip
        for k, (scenario, sep) in enumerate([("static_top", 0.3), ("stacked", 0.3)])
    ]


def test_fit_of_synthetic_truth_flights_writes_a_loadable_table_and_one_json_line(
    synthetic_flights, tmp_path, capsys
):
    out = tmp_path / "dw.toml"
    args = [*map(str, synthetic_flights), "--source", "plant", "--compare", "truth"]
    # the synthetic world applies commands at once: no latency, no motor lag
    args += ["--latency-s", "0", "--motor-lag-s", "0", "--out", str(out), "--json"]
    assert identify_downwash.main(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    result = json.loads(lines[-1])
    assert result["compare"]["inside"] == {"drag_coefficient": True, "spread": True}, lines
    lo, hi = result["interval95"]["drag_coefficient"]
    assert hi - lo < 0.2  # the synthetic flights hold almost no noise
    table = load_table(out)
    assert table.drag.drag_coefficient == pytest.approx(result["values"]["drag_coefficient"])
    assert table.fit.samples == result["samples"] and len(table.fit.logs) == 2
    dw = apply_table(params.downwash("controller"), table)
    assert dw.drag == table.drag and dw.jet == params.downwash("controller").jet


def _side_by_side(directory):
    """Two vehicles 2 m apart at 1 m for 2 s: no vehicle is ever below another."""
    meta = flight_meta("apart", {n: {"mass_kg": 0.034} for n in ("a", "b")})
    with FlightLogWriter(directory, "test", meta=meta) as log:
        for k in range(240):
            t = k / 120
            for name, x in (("a", 0.0), ("b", 2.0)):
                log.append_state(t, name, [x, 0, 1], [0, 0, 0], [0, 0, 0, 1], [0, 0, 0])
                log.append_command(t, name, 0.3335, [0, 0, 0], "ok", t)
    return directory


@pytest.mark.parametrize(
    "case, words",
    [
        ("empty", "not a flight log"),
        ("not_a_log", "not a flight log"),
        ("missing", "not a directory"),
        ("no_downwash", "no downwash samples"),
        ("wrong_source", "no 'mocap' states"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(case, words, tmp_path, capsys, synthetic_flights):
    d = tmp_path / case
    if case == "empty":
        d.mkdir()
    elif case == "not_a_log":
        d.mkdir()
        (d / "notes.txt").write_text("a flight, honestly\n")
    elif case == "no_downwash":
        _side_by_side(d)
    elif case == "wrong_source":
        d = synthetic_flights[0]  # plant states only
    status = identify_downwash.main([str(d)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err, err
    assert str(d) in err


def test_unknown_free_parameter_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        identify_downwash.main(["x", "--free", "c_d,mass"])
    assert info.value.code == 2
    assert "mass" in capsys.readouterr().err


def test_the_synthetic_samples_carry_the_downwash(synthetic_flights):
    from tools.identify.samples import vertical_samples
    from tools.knode.dataset import ActuatorModel

    s, counts = vertical_samples(synthetic_flights, 0.04, "plant", actuator=ActuatorModel())
    assert all(c > 20 for c in counts.values()), counts
    assert np.mean(s.accel) < -1.0  # the jet pushes the lower vehicle down (m/s^2)
