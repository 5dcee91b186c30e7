"""``[controllers.<v>] downwash_file``: an identified DW table, relative to the config file,
reaches the controller's constants and the hover check; a bad table is one ConfigError (and
through the command line one line, exit status 2) naming the config, the key and the reason."""

import pytest

from groundstation import cli
from groundstation.config import ConfigError, format_error, load_config
from models import params
from models.downwash_table import DownwashTable, FitProvenance, table_text
from models.params import DragSet
from tests.unit.test_config import CONFIG

TABLE = table_text(
    DownwashTable(DragSet(0.9, 0.08), None, FitProvenance(samples=10, interval95={"c": (0.8, 1)}))
)


def setup(tmp_path, table_text_=TABLE, key="default", rel="tables/dw.toml"):
    (tmp_path / "tables").mkdir(exist_ok=True)
    (tmp_path / rel).write_text(table_text_)
    text = (CONFIG / "tight_istack.toml").read_text()
    marker = f"[controllers.{key}]\n"
    assert marker in text or key != "default"
    if marker in text:
        text = text.replace(marker, f'{marker}downwash_file = "{rel}"\n', 1)
    else:
        text += f'\n[controllers.{key}]\ndownwash_file = "{rel}"\n'
    path = tmp_path / "flight.toml"
    path.write_text(text)
    return path


def test_a_relative_table_reaches_every_controllers_constants(tmp_path):
    cfg = load_config(setup(tmp_path))
    for c in cfg.controllers.values():
        assert c.downwash_file == (tmp_path / "tables" / "dw.toml").resolve()
        dw = c.downwash_params()
        assert dw.drag == DragSet(0.9, 0.08)
        assert dw.jet == params.downwash("controller").jet
    plain = load_config(CONFIG / "tight_istack.toml")
    assert all(
        c.downwash_params() == params.downwash("controller") for c in plain.controllers.values()
    )


def test_a_table_with_jet_constants_replaces_them(tmp_path):
    text = TABLE.replace("[fit]", "[jet]\nb_d = 9.0\nz0 = -5.0\n\n[fit]")
    dw = next(iter(load_config(setup(tmp_path, text)).controllers.values())).downwash_params()
    assert (dw.jet.b_d, dw.jet.z0) == (9.0, -5.0)
    assert (
        dw.jet.hover_induced_velocity_m_s
        == params.downwash("controller").jet.hover_induced_velocity_m_s
    )


def test_the_hover_check_uses_the_table(tmp_path):
    strong = TABLE.replace("drag_coefficient = 0.9", "drag_coefficient = 20.0")
    with pytest.raises(ConfigError) as info:
        load_config(setup(tmp_path, strong))
    assert info.value.key.startswith("formation.slots."), format_error(info.value)
    assert "to hover under the downwash" in info.value.reason


@pytest.mark.parametrize(
    "text, words",
    [
        (None, "file not found"),
        (TABLE.replace("spread = 0.08", "spread = -0.08"), "drag.spread: is -0.08; must be > 0"),
        (TABLE.replace("spread = 0.08", "spread = inf"), "drag.spread: must be finite"),
        (TABLE.replace("spread = 0.08", 'spread = "wide"'), "drag.spread: must be a number"),
        (TABLE.replace("[drag]", "[drag]\ncolour = 1"), "drag.colour: unknown key"),
        (TABLE.replace("schema_version = 1", "schema_version = 7"), "schema_version"),
        (TABLE.replace("c = [0.8, 1]", "c = [1, 0.8]"), "fit.interval95.c: must be [low, high]"),
        ("schema_version = 1\ndrag = 3", "drag: must be a table"),
        ("not toml [", "not valid TOML"),
    ],
)
def test_a_bad_table_is_one_config_error_naming_the_key(tmp_path, text, words, capsys):
    path = setup(tmp_path, text or TABLE)
    if text is None:
        (tmp_path / "tables" / "dw.toml").unlink()
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = format_error(info.value)
    assert info.value.key == "controllers.default.downwash_file", message
    assert words in message and str(path) in message and "\n" not in message, message
    assert str(tmp_path / "tables" / "dw.toml") in message
    assert info.value.__cause__ is None
    assert cli.main(["sim", str(path)]) == 2  # fails at load, before anything flies
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and words in err, err


def test_a_vehicle_tables_pointer_is_named_by_its_vehicle(tmp_path):
    bad = TABLE.replace("spread = 0.08", "spread = 0")
    cfg = load_config(CONFIG / "tight_istack.toml")
    vehicle = cfg.vehicle_names[0]
    with pytest.raises(ConfigError) as info:
        load_config(setup(tmp_path, bad, key=vehicle))
    assert info.value.key == f"controllers.{vehicle}.downwash_file"
