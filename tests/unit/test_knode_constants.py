"""A KNODE-DW residual completes only the DW constants it was trained on: the trainer records
them (models.knode.constants), a controller flying other constants refuses the residual (one
setup error, exit status 2), and a campaign study pairs a table with the residual trained on
it or is refused at load."""

from pathlib import Path

import pytest

from groundstation import cli
from groundstation.campaign.campaigns import expand, flight_config, load_campaign
from groundstation.config import load_config
from groundstation.errors import SetupError
from groundstation.residuals import residual_for
from models import knode, params
from models.downwash_table import DownwashTable, FitProvenance, controller_downwash, table_text
from models.params import DragSet
from models.schema import ConfigError
from tests.unit.test_campaign_scenarios import scenario_text, write
from tests.unit.test_config import CONFIG

TABLE = table_text(DownwashTable(DragSet(1.3, 0.07), None, FitProvenance(samples=10)))


def _model_on(tmp_path: Path, table: Path | None, name: str = "m") -> Path:
    """The shipped residual saved again as if trained on ``table`` (None: the set)."""
    shipped = knode.load_knode(knode.default_model_path())
    dw = controller_downwash("controller", table)
    training = {**shipped.metadata["training"]}
    training["dw_constants"] = knode.constants_record(dw, str(table or ""))
    npz, _ = knode.save_knode(shipped, tmp_path / name, training=training)
    return npz


def _flight(tmp_path: Path, model: Path | None) -> Path:
    """The tight I-stack (L1 KNODE-DW MPC everywhere) flying the table."""
    (tmp_path / "dw.toml").write_text(TABLE)
    text = (CONFIG / "tight_istack.toml").read_text()
    extra = 'downwash_file = "dw.toml"\n' + (f'knode_model = "{model}"\n' if model else "")
    text = text.replace("[controllers.default]\n", "[controllers.default]\n" + extra, 1)
    path = tmp_path / "flight.toml"
    path.write_text(text)
    return path


def test_older_models_and_records_give_the_constants_they_were_trained_on(tmp_path):
    shipped = knode.load_knode(knode.default_model_path())
    assert shipped.metadata["training"]["dw_constants"] == "controller"  # written before
    assert knode.trained_downwash(shipped) == params.downwash("controller")
    assert knode.trained_downwash(None) == params.downwash("controller")
    (tmp_path / "dw.toml").write_text(TABLE)
    on = knode.load_knode(_model_on(tmp_path, tmp_path / "dw.toml"))
    dw = knode.trained_downwash(on)
    assert (dw.drag.drag_coefficient, dw.drag.spread) == (1.3, 0.07)
    assert dw.jet == params.downwash("controller").jet
    assert not knode.same_constants(dw, params.downwash("controller"))
    assert "dw.toml" in knode.trained_on(on) and knode.trained_on(shipped) == "the controller set"
    broken = knode.KnodeResidual(
        on.arch, on.input_mean, on.input_std, on.branches,
        {"training": {"dw_constants": {"set": "controller", "spread": 1.0}}},
    )  # fmt: skip
    with pytest.raises(ValueError, match="needs drag_coefficient"):
        knode.trained_downwash(broken)


def test_a_controller_on_other_constants_refuses_the_residual(tmp_path, capsys):
    path = _flight(tmp_path, None)  # the shipped residual, trained on the controller set
    config = load_config(path)
    vehicle = config.vehicle_names[0]
    with pytest.raises(SetupError) as info:
        residual_for(config, vehicle)
    message = str(info.value)
    assert message.startswith(f"{vehicle}: the KNODE-DW residual")
    assert "the controller set (C_D 1.18" in message and "(C_D 1.3, S 0.07" in message
    assert "retrain" in message and "\n" not in message
    assert cli.main(["sim", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "retrain" in err, err


def test_the_residual_trained_on_the_table_is_flown(tmp_path):
    (tmp_path / "dw.toml").write_text(TABLE)
    model = _model_on(tmp_path, (tmp_path / "dw.toml").resolve())
    config = load_config(_flight(tmp_path, model))
    for vehicle in config.vehicle_names:
        assert residual_for(config, vehicle) is not None


STUDY = """schema_version = 1
name = "t"
trials = 1
scenario_dir = "{dir}"

[[studies]]
name = "a"
scenarios = ["mine"]
vary = "bottom"
variants = ["dw_mpc", "knode_dw_mpc"]
fixed = {{ top = "mpc", centre = "mpc" }}
downwash_file = "dw.toml"
{extra}
"""


def test_a_study_pairs_its_table_with_the_residual_trained_on_it(tmp_path):
    write(tmp_path, TABLE, "dw.toml")
    write(tmp_path, scenario_text(), "mine.toml")
    no_model = write(tmp_path, STUDY.format(dir=tmp_path, extra=""), "c0.toml")
    with pytest.raises(ConfigError) as info:
        load_campaign(no_model)
    assert info.value.key == "studies[0].variants" and "downwash_knode_model" in info.value.reason
    wrong = _model_on(tmp_path, None, "wrong")  # trained on the controller set
    text = STUDY.format(dir=tmp_path, extra=f'downwash_knode_model = "{wrong.name}"')
    with pytest.raises(ConfigError) as info:
        load_campaign(write(tmp_path, text, "c1.toml"))
    assert info.value.key == "studies[0].downwash_knode_model"
    assert "not on downwash_file" in info.value.reason
    missing = STUDY.format(dir=tmp_path, extra='downwash_knode_model = "nothing.npz"')
    with pytest.raises(ConfigError, match="file not found"):
        load_campaign(write(tmp_path, missing, "c2.toml"))
    right = _model_on(tmp_path, (tmp_path / "dw.toml").resolve(), "right")
    text = STUDY.format(dir=tmp_path, extra=f'downwash_knode_model = "{right.name}"')
    campaign = load_campaign(write(tmp_path, text, "c3.toml"))
    specs = {s.variant: s for s in expand(campaign)}
    scenario, config = flight_config(specs["knode_dw_mpc"])
    bottom, top = scenario.roles["bottom"], scenario.roles["top"]
    assert config.controllers[bottom].knode_model == str(right)
    assert config.controllers[top].knode_model != str(right)
    assert residual_for(config, bottom) is not None
    before = specs["knode_dw_mpc"].spec_hash
    _model_on(tmp_path, (tmp_path / "dw.toml").resolve(), "right")  # retrained: same file name
    (tmp_path / "right.json").write_text((tmp_path / "right.json").read_text() + " ")
    assert {s.variant: s for s in expand(campaign)}["knode_dw_mpc"].spec_hash != before
