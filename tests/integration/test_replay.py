"""Replay: a synthetic flight log (written with models.flightlog) becomes a recording with
the live layout; the CLI reports it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from groundstation.viz import SceneSpec, paths
from groundstation.viz.readback import read_recording
from groundstation.viz.replay import replay_to_rrd
from models.flightlog import FlightLogWriter, flight_meta
from tools import replay as replay_cli

VEHICLES = ("cf1", "cf2", "cf3")
DURATION_S, STATE_HZ, COMMAND_HZ = 2.0, 100.0, 50.0


def _write_log(directory: Path) -> Path:
    """A 2 s flight: plant truth and mocap states, commands, references, timing, events."""
    meta = flight_meta(
        "synthetic-1",
        {v: {"mass_kg": 0.034, "radio": f"mock://{v}"} for v in VEHICLES},
        formation={"name": "I-stack"},
        separation_m=[0.1, 0.12],
        geofence_m=[[-1.0, -1.0, -0.1], [3.0, 1.0, 2.0]],
    )
    with (
        FlightLogWriter(directory, "sim", meta=meta) as sim,
        FlightLogWriter(directory, "radio_a") as radio,
    ):
        sim.append_event(0.0, "launcher", "takeoff")
        for k in range(int(DURATION_S * STATE_HZ)):
            t = k / STATE_HZ
            for i, v in enumerate(VEHICLES):
                p = (0.4 * t, 0.0, 1.2 - 0.2 * i + 0.01 * math.sin(t))
                q = (0.0, 0.0, 0.0, 1.0)
                sim.append_state(t, v, p, (0.4, 0, 0), q, (0, 0, 0), source="plant")
                sim.append_state(t, v, p, (0.4, 0, 0), q, (0, 0, 0), source="mocap")
        for k in range(int(DURATION_S * COMMAND_HZ)):
            t = k / COMMAND_HZ
            for i, v in enumerate(VEHICLES):
                status = "hover" if (v == "cf3" and 40 <= k < 45) else "ok"
                radio.append_command(t, v, 0.33 + 0.001 * k, (0, 0, 0), status, state_t_s=t)
                radio.append_reference(t, v, (0.4 * t, 0.0, 1.2 - 0.2 * i), (0.4, 0, 0))
                latency = math.nan if k == 0 else 1.5
                radio.append_timing(t, v, 1.0 + i, 20.0, k // 50, latency, "ok")
        sim.append_event(1.0, "supervisor", "warn", vehicle="cf2", detail="close to cf1")
    return directory


@pytest.fixture(scope="module")
def flight_log(tmp_path_factory) -> Path:
    return _write_log(tmp_path_factory.mktemp("replay") / "flight")


def test_replay_produces_a_recording_with_the_live_layout(flight_log, tmp_path):
    out = replay_to_rrd(flight_log, tmp_path / "replay.rrd")
    assert out == tmp_path / "replay.rrd" and out.stat().st_size > 10_000
    rec = read_recording(out)
    assert rec.recording_id == "replay-synthetic-1" and rec.has_blueprint
    n_states, n_commands = int(DURATION_S * STATE_HZ), int(DURATION_S * COMMAND_HZ)
    for v in VEHICLES:
        assert rec.rows[paths.vehicle(v)] == n_states  # one source only (mocap), not both
        assert rec.rows[paths.body(v)] == n_states
        assert rec.rows[paths.reference(v)] == n_commands
        assert rec.rows[paths.THRUST.path(v)] == n_commands
        assert rec.rows[paths.SOLVE.path(v)] == n_commands
        assert rec.rows[paths.LATENCY.path(v)] == n_commands - 1  # the NaN is left out
        assert paths.separation(v) in rec.entity_paths
    assert paths.GEOFENCE in rec.entity_paths  # from meta.json
    # take-off, the supervisor's warning, cf3 going to hover and back to ok
    assert rec.rows[paths.EVENTS] == 4


def test_replayed_series_hold_the_logged_values(flight_log, tmp_path):
    rec = read_recording(replay_to_rrd(flight_log, tmp_path / "r.rrd"))
    t, thrust = rec.scalars(paths.THRUST.path("cf2"))
    np.testing.assert_allclose(thrust[:, 0], 0.33 + 0.001 * np.arange(t.size))
    np.testing.assert_allclose(t, np.arange(t.size) / COMMAND_HZ)
    t, err = rec.scalars(paths.Z_ERROR.path("cf1"))
    assert t[0] == 0.0 and t[-1] <= (DURATION_S * COMMAND_HZ - 1) / COMMAND_HZ + 1e-9  # ns
    np.testing.assert_allclose(err[:, 0], 0.01 * np.sin(t), atol=1e-12)


def test_replay_uses_a_given_scene_and_source(flight_log, tmp_path):
    scene = SceneSpec(("cf1",))
    rec = read_recording(
        replay_to_rrd(
            flight_log, tmp_path / "one.rrd", scene=scene, source="plant", recording_id="mine"
        )
    )
    assert rec.recording_id == "mine"
    assert paths.vehicle("cf1") in rec.entity_paths
    assert paths.vehicle("cf2") not in rec.entity_paths


def test_cli_writes_the_recording_and_ends_with_json(flight_log, tmp_path, capsys):
    out = tmp_path / "cli.rrd"
    assert replay_cli.main([str(flight_log), "--out", str(out), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert figures["recording"] == str(out) and out.exists()
    assert figures["entities"] > 40 and figures["rows"] > 0


def test_cli_reports_a_missing_log(tmp_path, capsys):
    assert replay_cli.main([str(tmp_path / "nope")]) == 2
    assert "not a flight directory" in capsys.readouterr().err


def test_cli_with_a_config_keeps_the_logs_vehicles(tmp_path, capsys):
    log_dir = tmp_path / "two"
    with FlightLogWriter(log_dir, "sim", meta=flight_meta("two", {"top": {}, "low": {}})) as w:
        for k in range(10):
            w.append_state(k * 0.01, "top", (0, 0, 1.2), (0, 0, 0), (0, 0, 0, 1), (0, 0, 0))
            w.append_command(k * 0.01, "low", 0.33, (0, 0, 0))  # low: commands, no states
    config = Path(__file__).parents[2] / "config" / "tight_istack.toml"
    out = tmp_path / "two.rrd"
    assert replay_cli.main([str(log_dir), "--out", str(out), "--config", str(config)]) == 0
    rec = read_recording(out)
    assert rec.rows[paths.vehicle("top")] == 10 and rec.rows[paths.THRUST.path("low")] == 10
    assert paths.vehicle("cf1") not in rec.entity_paths
    assert paths.GEOFENCE in rec.entity_paths  # from the config, the log's meta has none


def _spoil_field(d: Path) -> Path:
    with (d / "events.sim.csv").open("a") as fh:
        fh.write('1.0,sim,,note,"' + "x" * 10_000_000 + '"\n')
    return d / "events.sim.csv"


def _spoil_utf8(d: Path) -> Path:
    path = d / "states.sim.csv"
    path.write_bytes(path.read_bytes() + b"1.0,cf1,\xff\xfe\n")
    return path


def _spoil_meta(d: Path) -> Path:
    path = d / "meta.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "geofence_m": "everywhere"}))
    return path


@pytest.mark.parametrize("spoil", [_spoil_field, _spoil_utf8, _spoil_meta])
def test_cli_names_the_file_of_a_bad_log_in_one_line(flight_log, tmp_path, capsys, spoil):
    log_dir = tmp_path / "bad"
    log_dir.mkdir()
    for f in flight_log.iterdir():
        if f.is_file():
            (log_dir / f.name).write_bytes(f.read_bytes())
    bad = spoil(log_dir)
    assert replay_cli.main([str(log_dir), "--out", str(tmp_path / "bad.rrd")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"replay error: {bad}: ") and err.count("\n") == 1, err
