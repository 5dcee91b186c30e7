"""FlightView and its sinks: a synthetic 2 s flight of 3 vehicles, saved and read back."""

from __future__ import annotations

import math
import socket
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from groundstation.config import load_config
from groundstation.messages import Command, FlightEvent, Reference, TimingStats, VehicleState
from groundstation.viz import FlightView, SceneSpec, SinkError, open_recording, paths
from groundstation.viz.readback import read_recording
from groundstation.viz.synthetic import BOB_M, flight_messages
from groundstation.viz.throttle import ControllerDiagnostics
from groundstation.viz.view import event_level

VEHICLES = ("cf1", "cf2", "cf3")
CONFIG = Path(__file__).parents[2] / "config" / "tight_istack.toml"


def _log_directly(view: FlightView, msgs) -> None:
    for msg in msgs:
        if isinstance(msg, VehicleState):
            view.log_state(msg)
        elif isinstance(msg, Reference):
            view.log_reference(msg)
        elif isinstance(msg, Command):
            view.log_command(msg)
        elif isinstance(msg, TimingStats):
            view.log_timing(msg)
        elif isinstance(msg, FlightEvent):
            view.log_event(msg)
        elif isinstance(msg, ControllerDiagnostics):
            view.log_prediction(msg.vehicle, msg.t_s, msg.predicted_states)
            view.log_l1(msg.vehicle, msg.t_s, msg.l1_estimate)


@pytest.fixture(scope="module")
def saved_flight(tmp_path_factory) -> Path:
    """A 2 s flight (states 60 Hz, control 20 Hz) logged message by message into an .rrd."""
    out = tmp_path_factory.mktemp("viz") / "flight.rrd"
    scene = SceneSpec(VEHICLES, geofence_m=((-1.0, -1.0, -0.1), (3.0, 1.0, 2.0)))
    view = FlightView.open(scene, "test-flight", "save", out)
    _log_directly(view, flight_messages(VEHICLES, 2.0, state_rate_hz=60.0, command_rate_hz=20.0))
    view.close()
    return out


def test_saved_recording_is_readable_with_every_vehicle(saved_flight):
    assert saved_flight.stat().st_size > 10_000
    rec = read_recording(saved_flight)
    assert rec.application_id == "tight-formation"
    assert rec.recording_id == "test-flight"
    assert rec.has_blueprint
    for name in VEHICLES:
        assert rec.rows[paths.vehicle(name)] == 120  # 60 Hz for 2 s
        assert rec.rows[paths.body(name)] == 120
        assert rec.rows[paths.reference(name)] == 40
        assert rec.rows[paths.prediction(name)] == 40
        assert rec.rows[paths.THRUST.path(name)] == 40
        assert rec.rows[paths.SOLVE.path(name)] == 40
        assert rec.rows[paths.L1.path(name)] == 40
        for static in (paths.separation(name), paths.downwash(name), paths.body_model(name)):
            assert static in rec.entity_paths
    assert paths.GEOFENCE in rec.entity_paths and paths.FLOOR in rec.entity_paths
    assert rec.rows[paths.EVENTS] == 1


def test_z_error_is_state_minus_latest_reference(saved_flight):
    t, err = read_recording(saved_flight).scalars(paths.Z_ERROR.path("cf2"))
    assert t.size > 100
    # the synthetic reference height is constant, so the error is exactly the vehicle's bob
    np.testing.assert_allclose(err[:, 0], BOB_M * np.sin(2.0 * math.pi * t + 1.0), atol=1e-9)
    assert np.ptp(err) > BOB_M


def test_l1_series_has_three_components(saved_flight):
    _, l1 = read_recording(saved_flight).scalars(paths.L1.path("cf3"))
    assert l1.shape[1] == 3
    np.testing.assert_allclose(l1[:, 2], -0.6)


def test_memory_sink_holds_the_recording(tmp_path):
    view = FlightView.open(SceneSpec(("cf1",)), "mem", "memory")
    state = next(m for m in flight_messages(("cf1",), 0.1) if isinstance(m, VehicleState))
    view.log_state(state)
    view.stream.flush()
    data = view.sink.memory.drain_as_bytes()
    view.close()
    (tmp_path / "mem.rrd").write_bytes(data)
    rec = read_recording(tmp_path / "mem.rrd")
    assert rec.recording_id == "mem" and rec.rows[paths.vehicle("cf1")] == 1


def test_off_sink_writes_nothing_and_accepts_calls(tmp_path):
    view = FlightView.open(SceneSpec(("cf1",)), "off", "off", tmp_path / "never.rrd")
    assert not view.enabled
    view.close()
    assert not (tmp_path / "never.rrd").exists()


def test_spawn_is_refused_under_pytest(tmp_path):
    saved = open_recording("s", "spawn", tmp_path / "s.rrd")
    assert saved.mode == "save" and saved.path == tmp_path / "s.rrd"
    saved.stream.disconnect()
    assert open_recording("s", "spawn").mode == "off"


def test_bad_sink_requests_are_errors():
    with pytest.raises(SinkError, match="needs a recording path"):
        open_recording("x", "save")
    with pytest.raises(SinkError, match="must be one of"):
        open_recording("x", "window")


def test_two_writers_share_one_recording_id(tmp_path):
    a = FlightView.open(SceneSpec(("cf1",)), "shared", "save", tmp_path / "a.rrd")
    b = FlightView.open(SceneSpec(("cf1",)), "shared", "save", tmp_path / "b.rrd", blueprint=False)
    a.log_l1("cf1", 0.5, [0.0, 0.0, 1.0])
    b.log_text(0.5, "from another process")
    a.close()
    b.close()
    ra, rb = read_recording(tmp_path / "a.rrd"), read_recording(tmp_path / "b.rrd")
    assert ra.recording_id == rb.recording_id == "shared"
    assert ra.has_blueprint and not rb.has_blueprint
    assert rb.rows == {paths.EVENTS: 1, "__properties": 0}


def test_bad_arrays_are_rejected(tmp_path):
    view = FlightView.open(SceneSpec(("cf1",)), "bad", "memory")
    with pytest.raises(ValueError, match="predicted states"):
        view.log_prediction("cf1", 0.0, np.zeros(10))
    with pytest.raises(ValueError, match="3 numbers"):
        view.log_l1("cf1", 0.0, [1.0, 2.0])
    with pytest.raises(ValueError, match="components"):
        view.log_series_columns(paths.L1, "cf1", [0.0, 1.0], [1.0, 2.0])
    view.close()


def test_scene_from_the_shipped_config():
    scene = SceneSpec.from_config(load_config(CONFIG))
    assert scene.vehicles == VEHICLES
    assert scene.separation_m == (0.1, 0.1)
    assert scene.geofence_m == ((-1.5, -1.5, -0.1), (3.5, 1.5, 2.0))
    with pytest.raises(ValueError, match="repeat"):
        SceneSpec(("cf1", "cf1"))


@pytest.mark.parametrize(
    ("kind", "level"),
    [
        ("collision", rr.TextLogLevel.ERROR),
        ("verdict_stop", rr.TextLogLevel.ERROR),
        ("verdict_land", rr.TextLogLevel.WARN),
        ("mocap_stale", rr.TextLogLevel.WARN),
        ("takeoff", rr.TextLogLevel.INFO),
    ],
)
def test_event_levels(kind, level):
    assert event_level(kind) == level


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_url_streams_to_a_running_viewer_and_still_saves(tmp_path):
    server = rr.RecordingStream("tight-formation", recording_id="server")
    url = server.serve_grpc(grpc_port=_free_port())  # stands in for a running viewer
    live = FlightView.open(SceneSpec(("cf1",)), "live", "spawn", url=url)
    assert live.sink.mode == "spawn" and live.sink.url == url
    live.log_l1("cf1", 0.1, [0.0, 0.0, 1.0])
    live.close()
    tee = FlightView.open(SceneSpec(("cf1",)), "tee", "save", tmp_path / "tee.rrd", url=url)
    tee.log_l1("cf1", 0.1, [0.0, 0.0, 1.0])
    tee.close()
    server.disconnect()
    assert read_recording(tmp_path / "tee.rrd").rows[paths.L1.path("cf1")] == 1


@pytest.mark.slow
def test_an_unreachable_viewer_does_not_lose_the_file(tmp_path):
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"  # nobody listens
    view = FlightView.open(SceneSpec(("cf1",)), "lonely", "save", tmp_path / "l.rrd", url=url)
    view.log_l1("cf1", 0.1, [0.0, 0.0, 1.0])
    view.close()  # warns after the flush timeout instead of raising
    assert read_recording(tmp_path / "l.rrd").rows[paths.L1.path("cf1")] == 1
