"""A setup whose logs, recording or sockets cannot go where it says: one line, exit status 2,
no traceback, and no run or socket directory left behind (through the command line)."""

import tempfile
from pathlib import Path

import pytest

from groundstation import cli

BAD = Path(__file__).resolve().parents[1] / "data" / "bad_config"
CASES = {
    "logging_dir_under_file": "logging.directory: ",
    "ipc_dir_too_long": "bus.ipc_dir: socket path",
    "vehicle_name_5000_chars": "name is 5000 characters",
    "radio_uri_hex_case": "vehicles.cf2.radio_uri: same as vehicles.cf1",
    "verdict_period_below_command": "supervisor.verdict_period_s: ",
    "slot_on_geofence_boundary": "formation.slots.cf1: ",
    "recording_path_unwritable": "viewer.recording_path: ",
}


def socket_dirs() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob("gs-*")}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_bad_path_or_name_is_one_line_and_exit_2_without_leftovers(name, tmp_path, capsys):
    before = socket_dirs()
    status = cli.main(["dry-run", str(BAD / f"{name}.toml"), "--run-root", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and CASES[name] in err and "Traceback" not in err, err
    assert str(BAD / f"{name}.toml") in err
    assert not list(tmp_path.iterdir()) and socket_dirs() <= before


def test_a_temporary_directory_too_long_for_sockets_is_a_setup_error(tmp_path, monkeypatch,
                                                                      capsys):  # fmt: skip
    deep = tmp_path / ("t" * 90)
    deep.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(deep))
    runs = tmp_path / "runs"
    config = BAD.parent.parent / "processes" / "configs" / "short_istack.toml"
    status = cli.main(["dry-run", str(config), "--run-root", str(runs)])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("setup error: the temporary directory"), err
    assert err.count("\n") == 1 and not runs.exists() and not list(deep.iterdir())


def test_a_run_root_under_a_file_is_a_setup_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    config = BAD.parent.parent / "processes" / "configs" / "short_istack.toml"
    before = socket_dirs()
    status = cli.main(["dry-run", str(config), "--run-root", str(blocker / "runs")])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("setup error: cannot make a run directory"), err
    assert socket_dirs() <= before
