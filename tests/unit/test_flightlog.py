"""Flight-log format: write, truncate like a killed process, merge writers, read without us."""

import csv
import json

import numpy as np
import pytest

from models.flightlog import (
    FORMAT_VERSION,
    STREAM_COLUMNS,
    FlightLogError,
    FlightLogWriter,
    flight_meta,
    read_flight_log,
)

RNG = np.random.default_rng(3)


def random_state():
    q = RNG.normal(size=4)
    return np.r_[RNG.normal(size=6), q / np.linalg.norm(q), RNG.normal(size=3)]


def meta():
    return flight_meta(
        "test-flight",
        {"cf1": {"mass_kg": 0.034, "radio": "mock://cf1"}, "cf2": {"mass_kg": 0.035}},
        formation={"name": "stacked", "slots": {"cf1": [0, 0, 0.3], "cf2": [0, 0, 0]}},
        controllers={"cf1": "mpc", "cf2": "knode_dw_mpc"},
    )


def test_round_trip_is_exact(tmp_path):
    xs = [random_state() for _ in range(5)]
    with FlightLogWriter(tmp_path, "sim", meta=meta()) as w:
        for k, x in enumerate(xs):
            w.append_state_vector(0.01 * k, "cf1", x, source="plant")
            w.append_command(0.01 * k, "cf1", 0.3 + k, x[10:13], "ok", state_t_s=0.01 * k)
            w.append_reference(0.01 * k, "cf1", x[:3], x[3:6])
            w.append_timing(0.01 * k, "cf1", 0.4, 2.5, k, 3.1, "ok")
        w.append_event(0.02, "supervisor", "warn", "cf1", 'text, with "quotes"\nand a newline')
    log = read_flight_log(tmp_path)
    t, x = log.states("cf1")
    np.testing.assert_array_equal(t, 0.01 * np.arange(5))
    np.testing.assert_array_equal(x, np.array(xs))
    tu, u = log.commands("cf1")
    np.testing.assert_array_equal(u[:, 0], 0.3 + np.arange(5))
    np.testing.assert_array_equal(u[:, 1:], np.array(xs)[:, 10:13])
    _, ref = log.references("cf1")
    np.testing.assert_array_equal(ref, np.array(xs)[:, :6])
    assert log.timing("cf1")["late_ticks"].tolist() == [0, 1, 2, 3, 4]
    (ev,) = log.events()
    assert (ev.source, ev.vehicle, ev.kind) == ("supervisor", "cf1", "warn")
    assert ev.detail == 'text, with "quotes" and a newline'
    assert log.meta["format_version"] == FORMAT_VERSION
    assert log.meta["vehicles"]["cf2"]["mass_kg"] == 0.035
    assert log.vehicles() == ["cf1", "cf2"]
    assert log.sources("cf1") == ["plant"]


def test_rows_reach_the_file_before_close(tmp_path):
    w = FlightLogWriter(tmp_path, "radio0")
    w.append_command(1.0, "cf1", 0.33, [0, 0, 0])
    text = (tmp_path / "commands.radio0.csv").read_text()
    assert text.count("\n") == 2  # header and the row, flushed without close()
    w.close()


def test_truncated_last_line_is_dropped(tmp_path):
    with FlightLogWriter(tmp_path, "mocap") as w:
        for k in range(3):
            w.append_state_vector(k * 0.1, "cf1", random_state())
    path = tmp_path / "states.mocap.csv"
    with path.open("a") as fh:
        fh.write("0.3,cf1,mocap,1.0,2.0,")  # a process killed mid-row
    log = read_flight_log(tmp_path)
    t, x = log.states("cf1")
    assert t.size == 3 and x.shape == (3, 13)
    assert log.dropped_partial_rows == 1


def test_a_malformed_middle_row_is_an_error_naming_the_file(tmp_path):
    with FlightLogWriter(tmp_path, "mocap") as w:
        w.append_state_vector(0.0, "cf1", random_state())
    path = tmp_path / "states.mocap.csv"
    with path.open("a") as fh:
        fh.write("0.1,cf1,mocap,1.0\n0.2,cf1,mocap" + ",0" * 13 + "\n")
    with pytest.raises(FlightLogError, match="states.mocap.csv"):
        read_flight_log(tmp_path)


def test_two_writers_are_merged_in_time(tmp_path):
    with FlightLogWriter(tmp_path, "launcher", meta=meta()) as launcher:
        launcher.append_event(0.0, "launcher", "start")
    with FlightLogWriter(tmp_path, "mocap") as mocap, FlightLogWriter(tmp_path, "radio0") as r0:
        for k in range(4):
            mocap.append_state_vector(0.1 * k, "cf1", random_state())
            mocap.append_state_vector(0.1 * k, "cf2", random_state())
            r0.append_command(0.1 * k + 0.05, "cf1", 0.33, [0, 0, 0], state_t_s=0.1 * k)
            r0.append_event(0.1 * k + 0.01, "radio0", "tick", "cf1")
    with FlightLogWriter(tmp_path, "radio1") as r1:
        for k in range(4):
            r1.append_command(0.1 * k + 0.02, "cf2", 0.34, [0, 0, 0])
    log = read_flight_log(tmp_path)
    assert log.states("cf2")[0].size == 4
    assert np.all(np.diff(log.tables["commands"]["t_s"]) > 0)
    assert log.commands("cf2")[1][:, 0].tolist() == [0.34] * 4
    kinds = [e.kind for e in log.events()]
    assert kinds[0] == "start" and kinds.count("tick") == 4
    commands = log.tables["commands"]
    from_cf2 = commands["vehicle"] == "cf2"
    assert np.all(np.isnan(commands["state_t_s"][from_cf2]))  # not given: NaN
    assert np.all(commands["state_t_s"][~from_cf2] == 0.1 * np.arange(4))


def test_two_state_sources_must_be_chosen(tmp_path):
    with FlightLogWriter(tmp_path, "sim") as w:
        w.append_state_vector(0.0, "cf1", random_state(), source="plant")
        w.append_state_vector(0.0, "cf1", random_state(), source="mocap")
    log = read_flight_log(tmp_path)
    with pytest.raises(FlightLogError, match="source"):
        log.states("cf1")
    assert log.states("cf1", source="mocap")[1].shape == (1, 13)


def test_wrong_format_version_is_refused(tmp_path):
    FlightLogWriter(tmp_path, "x", meta={**meta(), "format_version": 99}).close()
    with pytest.raises(FlightLogError, match="format_version"):
        read_flight_log(tmp_path)


def test_readable_with_only_csv_and_json(tmp_path):
    x = random_state()
    with FlightLogWriter(tmp_path, "sim", meta=meta()) as w:
        w.append_state_vector(0.5, "cf1", x, source="plant")
        w.append_command(0.5, "cf1", 0.31, [0.1, -0.2, 0.3], "hover", 0.49)
    info = json.loads((tmp_path / "meta.json").read_text())
    assert info["streams"]["states"] == list(STREAM_COLUMNS["states"])
    with (tmp_path / "states.sim.csv").open(newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["vehicle"] == "cf1" and row["source"] == "plant"
    assert float(row["qw"]) == x[9] and float(row["wz_rad_s"]) == x[12]
    with (tmp_path / "commands.sim.csv").open(newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert (float(row["thrust_n"]), row["status"], float(row["state_t_s"])) == (0.31, "hover", 0.49)


def test_empty_flight_reads_as_empty_arrays(tmp_path):
    FlightLogWriter(tmp_path, "sim", meta=meta()).close()
    log = read_flight_log(tmp_path)
    t, x = log.states("cf1")
    assert t.shape == (0,) and x.shape == (0, 13)
    assert log.commands("cf1")[1].shape == (0, 4)
    assert log.events() == []


def test_bad_values_are_refused_when_written(tmp_path):
    with FlightLogWriter(tmp_path, "sim") as w:
        with pytest.raises(ValueError, match="position_m"):
            w.append_state(0.0, "cf1", [0, 0], [0, 0, 0], [0, 0, 0, 1])
        with pytest.raises(ValueError, match="10 or 13"):
            w.append_state_vector(0.0, "cf1", np.zeros(7))
    with pytest.raises(ValueError, match="writer name"):
        FlightLogWriter(tmp_path, "bad/name")


def test_an_existing_file_is_continued_only_on_request(tmp_path):
    with FlightLogWriter(tmp_path, "mocap") as w:
        w.append_state_vector(0.0, "cf1", random_state())
    with FlightLogWriter(tmp_path, "mocap") as w, pytest.raises(FileExistsError):
        w.append_state_vector(0.1, "cf1", random_state())
    with FlightLogWriter(tmp_path, "mocap", append=True) as w:
        w.append_state_vector(0.2, "cf1", random_state())
    assert read_flight_log(tmp_path).states("cf1")[0].tolist() == [0.0, 0.2]


def test_a_writer_restarted_after_a_partial_row_keeps_the_log_readable(tmp_path):
    w = FlightLogWriter(tmp_path, "radio_a")
    w.append_command(1.0, "cf1", 0.3, (0.0, 0.0, 0.0), "ok", 0.99, 0.995)
    w.close()
    path = tmp_path / "commands.radio_a.csv"
    with path.open("a") as fh:
        fh.write("1.0025,cf1,0.31,0.0,")  # killed mid-row
    again = FlightLogWriter(tmp_path, "radio_a", append=True)
    again.append_command(2.0, "cf1", 0.32, (0.0, 0.0, 0.0), "ok", 1.99, 1.995)
    again.close()
    t, u = read_flight_log(tmp_path).commands("cf1")
    assert t.tolist() == [1.0, 2.0] and u[:, 0].tolist() == [0.3, 0.32]


def test_buffered_rows_reach_the_file_on_flush(tmp_path):
    w = FlightLogWriter(tmp_path, "ctl", flush_every_s=60.0)
    w.append_timing(1.0, "cf1", 0.2, 2.5, 0, 4.0, "ok")
    path = tmp_path / "timing.ctl.csv"
    assert path.read_text().count("\n") <= 1, "buffered: at most the header is out"
    w.flush()
    assert path.read_text().count("\n") == 2
    w.close()


def test_a_10_mb_field_is_an_error_naming_the_file_and_line(tmp_path):
    with FlightLogWriter(tmp_path, "launcher") as w:
        w.append_event(0.0, "launcher", "phase", "", "ok")
    path = tmp_path / "events.launcher.csv"
    with path.open("a") as fh:
        fh.write('1.0,launcher,,phase,"' + "x" * 10_000_000 + '"\n')
    with pytest.raises(FlightLogError, match=r"events\.launcher\.csv: line 3: field larger"):
        read_flight_log(tmp_path)


def test_the_writer_never_writes_a_field_the_reader_refuses(tmp_path):
    with FlightLogWriter(tmp_path, "launcher") as w:
        w.append_event(0.0, "launcher", "note", "", "y" * 10_000_000)
    (event,) = read_flight_log(tmp_path).events()
    assert event.detail.startswith("yyy") and event.detail.endswith("...")
    assert len(event.detail) <= 10_000


@pytest.mark.parametrize("name", ["states.mocap.csv", "meta.json"])
def test_bad_utf8_is_an_error_naming_the_file(tmp_path, name):
    with FlightLogWriter(tmp_path, "mocap", meta=meta()) as w:
        w.append_state_vector(0.0, "cf1", random_state())
    path = tmp_path / name
    path.write_bytes(path.read_bytes()[:40] + b"\xff\xfe" + path.read_bytes()[40:])
    with pytest.raises(FlightLogError, match=f"{name}: not UTF-8 text"):
        read_flight_log(tmp_path)


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda m: [m], "must hold a JSON object, not list"),
        (lambda m: {**m, "format_version": "2"}, "format_version is '2'"),
        (lambda m: {**m, "vehicles": ["cf1"]}, "vehicles must be a JSON object, not list"),
        (lambda m: {**m, "flight_id": 7}, "flight_id must be a JSON string, not int"),
        (lambda m: {**m, "separation_m": [0.1]}, "separation_m must be 2 numbers"),
        (lambda m: {**m, "geofence_m": [[0, 0, "a"], [1, 1, 1]]}, "geofence_m must be 2 x 3"),
    ],
)
def test_a_wrong_typed_meta_json_is_an_error_naming_the_file(tmp_path, change, words):
    (tmp_path / "meta.json").write_text(json.dumps(change(meta())))
    with pytest.raises(FlightLogError, match="meta.json: " + words.replace("'", "'")):
        read_flight_log(tmp_path)


def test_a_restarted_writer_after_a_partial_row_longer_than_a_megabyte(tmp_path):
    w = FlightLogWriter(tmp_path, "launcher")
    w.append_event(1.0, "launcher", "phase", "", "arm")
    w.close()
    with (tmp_path / "events.launcher.csv").open("a") as fh:
        fh.write('1.5,launcher,,note,"' + "z" * 3_000_000)  # killed mid-row
    again = FlightLogWriter(tmp_path, "launcher", append=True)
    again.append_event(2.0, "launcher", "phase", "", "land")
    again.close()
    assert [e.detail for e in read_flight_log(tmp_path).events()] == ["arm", "land"]


def test_a_restarted_writer_after_a_partial_header_writes_a_new_one(tmp_path):
    (tmp_path / "events.launcher.csv").write_text("t_s,sour")
    with FlightLogWriter(tmp_path, "launcher", append=True) as w:
        w.append_event(2.0, "launcher", "phase", "", "land")
    assert [e.detail for e in read_flight_log(tmp_path).events()] == ["land"]
