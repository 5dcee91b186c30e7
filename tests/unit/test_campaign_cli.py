"""The campaign command: a bad file is one line and status 2; a campaign whose trials fail
says which and why, writes its summary and exits 1 (no simulation needed for either)."""

from pathlib import Path

from groundstation.cli import main

ROOT = Path(__file__).resolve().parents[2]

ALL_BAD = f"""schema_version = 1
name = "bad"
trials = 1
scenario_dir = "{ROOT / "config" / "scenarios"}"

[[studies]]
name = "s"
scenarios = ["istack_tight", "nowhere"]
vary = "centre"
variants = ["warp_mpc"]
"""


def test_bad_campaign_file_is_one_line_and_status_2(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(ALL_BAD.replace("trials = 1", "trails = 1"))
    assert main(["campaign", str(path), "--no-progress", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"config error: {path}: trails: unknown key")
    assert len(err.splitlines()) == 1


def test_failed_trials_are_listed_and_the_summary_written(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(ALL_BAD)
    out = tmp_path / "o"
    report = tmp_path / "docs" / "results.md"
    argv = ["campaign", str(path), "--no-progress", "--out", str(out), "--report", str(report)]
    assert main(argv) == 1
    text = capsys.readouterr().out
    assert "0 of 2 ok" in text
    assert "error: s__istack_tight__warp_mpc__s1: unknown controller 'warp_mpc'" in text
    assert "error: s__nowhere__warp_mpc__s1: scenario 'nowhere' not found" in text
    assert (out / "summary.md").is_file() and (out / "records").is_dir()
    assert "unknown controller 'warp_mpc'" in report.read_text()
