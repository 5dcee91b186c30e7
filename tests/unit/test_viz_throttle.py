"""ThrottledView keeps the latest 3D values, every series sample, and flushes at its rate;
run_viewer feeds it from an iterable or a callable."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from groundstation.messages import (
    Command,
    ControlDiagnostics,
    FlightPhase,
    Heartbeat,
    VehicleState,
    Verdict,
)
from groundstation.viz import FlightView, SceneSpec, paths
from groundstation.viz.readback import read_recording
from groundstation.viz.runner import run_viewer
from groundstation.viz.synthetic import flight_messages
from groundstation.viz.throttle import ControllerDiagnostics, ThrottledView


class SpyView:
    """Records what the throttle asks a FlightView to log."""

    enabled = True

    def __init__(self) -> None:
        self.states: list[VehicleState] = []
        self.references: list = []
        self.predictions: list = []
        self.events: list = []
        self.series: dict[tuple[str, str], list] = defaultdict(list)
        self.closed = False

    def log_state(self, msg, *, series=True):
        assert series is False  # series go through columns
        self.states.append(msg)

    def log_reference(self, msg):
        self.references.append(msg)

    def log_prediction(self, vehicle, t_s, states):
        self.predictions.append((vehicle, t_s, states))

    def log_event(self, msg):
        self.events.append(msg)

    def log_series_columns(self, series, key, t_s, values):
        self.series[(series.name, key)].append((list(t_s), list(values)))

    def close(self):
        self.closed = True


def _state(vehicle: str, t: float, z: float) -> VehicleState:
    return VehicleState(
        t_s=t,
        seq=0,
        vehicle=vehicle,
        source="mocap",
        position_m=(0.0, 0.0, z),
        velocity_m_s=(0.0, 0.0, 0.0),
        quaternion_xyzw=(0.0, 0.0, 0.0, 1.0),
        body_rates_rad_s=(0.0, 0.0, 0.0),
        valid=True,
    )


def _command(vehicle: str, t: float, status: str = "ok") -> Command:
    return Command(
        t_s=t,
        seq=0,
        vehicle=vehicle,
        thrust_n=0.3 + t,
        body_rates_rad_s=(0, 0, 0),
        status=status,
        state_t_s=t,
    )


def _verdict(t: float, level: str) -> Verdict:
    return Verdict(
        t_s=t, seq=0, level=level, reasons=("r",) if level != "ok" else (), valid_for_s=0.1
    )


def test_only_the_latest_state_per_vehicle_is_logged():
    spy = SpyView()
    throttle = ThrottledView(spy, rate_hz=30.0)
    for k in range(50):
        throttle.offer(_state("cf1", k * 0.0025, 1.0 + k * 0.001))
        throttle.offer(_state("cf2", k * 0.0025, 0.8))
    assert spy.states == []  # offer never logs
    throttle.flush(0.0)
    assert [(s.vehicle, s.position_m[2]) for s in spy.states] == [("cf1", 1.049), ("cf2", 0.8)]
    throttle.flush(1.0)
    assert len(spy.states) == 2  # nothing new: nothing logged again


def test_flushes_happen_at_the_configured_rates():
    spy = SpyView()
    throttle = ThrottledView(spy, rate_hz=30.0, series_rate_hz=5.0)
    logged_at = []
    for k in range(1000):  # asked to flush every millisecond for one second
        now = k * 1e-3
        throttle.offer(_state("cf1", now, 1.0))
        if throttle.flush(now):
            logged_at.append(now)
    assert throttle.counts.flushes == 30
    assert throttle.counts.series_flushes == 5
    gaps = np.diff(logged_at)
    assert gaps.min() >= 1.0 / 30.0 - 1e-9
    assert len(spy.states) == 30


def test_series_keep_every_sample_between_flushes():
    spy = SpyView()
    throttle = ThrottledView(spy, series_rate_hz=5.0)
    throttle.flush(0.0)
    for k in range(40):
        throttle.offer(_command("cf1", k * 0.0025))
    throttle.flush(0.1)  # 3D due, series not yet
    assert spy.series == {}
    throttle.flush(0.2)
    ((t, values),) = spy.series[(paths.THRUST.name, "cf1")]
    assert len(t) == 40 and values[-1] == (pytest.approx(0.3 + 39 * 0.0025),)


def test_series_latest_only_when_history_is_off():
    spy = SpyView()
    throttle = ThrottledView(spy, keep_series_history=False)
    for k in range(40):
        throttle.offer(_command("cf1", k * 0.0025))
    throttle.flush(0.0)
    ((t, _),) = spy.series[(paths.THRUST.name, "cf1")]
    assert t == [pytest.approx(39 * 0.0025)]


def test_series_buffer_is_bounded():
    spy = SpyView()
    throttle = ThrottledView(spy, max_samples=10)
    for k in range(25):
        throttle.offer(_command("cf1", k * 0.001))
    throttle.flush(0.0)
    assert len(spy.series[(paths.THRUST.name, "cf1")][0][0]) == 10
    assert throttle.counts.dropped_samples == 15


def test_a_short_stop_between_flushes_still_shows():
    spy = SpyView()
    throttle = ThrottledView(spy)
    for t, level in [(0.0, "ok"), (0.01, "stop"), (0.02, "ok"), (0.03, "ok")]:
        throttle.offer(_verdict(t, level))
    throttle.offer(_command("cf1", 0.01, "failsafe"))
    throttle.offer(Heartbeat(t_s=0.0, seq=0, process="radio_a", state="ready"))
    throttle.flush(0.0)
    kinds = [e.kind for e in spy.events]
    assert kinds == ["verdict_stop", "verdict_ok", "command_failsafe", "process_ready"]
    assert spy.events[0].detail == "ok -> stop: r"
    ((_, levels),) = spy.series[(paths.VERDICT.name, paths.VERDICT_KEY)]
    assert [v[0] for v in levels] == [0.0, 3.0, 0.0, 0.0]


def test_diagnostics_keep_latest_plan_and_every_l1_sample():
    spy = SpyView()
    throttle = ThrottledView(spy)
    plan = np.zeros((21, 10))
    for k in range(4):
        plan[:, 0] = k
        throttle.offer_diagnostics("cf1", k * 0.0025, plan, np.array([0.0, 0.0, k]))
    throttle.flush(0.0)
    ((vehicle, _, states),) = spy.predictions
    assert vehicle == "cf1" and np.all(states[:, 0] == 3)  # copied at offer, latest kept
    ((t, values),) = spy.series[(paths.L1.name, "cf1")]
    assert [v[2] for v in values] == [0.0, 1.0, 2.0, 3.0]


def test_unknown_items_are_counted_not_raised():
    spy = SpyView()
    throttle = ThrottledView(spy)
    throttle.offer("not a message")
    throttle.offer(None)
    assert throttle.counts.ignored == 2 and throttle.counts.offered == 2


def test_run_viewer_over_an_iterable_offers_all_and_flushes_at_the_end():
    spy = SpyView()
    throttle = ThrottledView(spy)
    msgs = [_state("cf1", k * 0.01, 1.0 + k) for k in range(10)]
    counts = run_viewer(msgs, throttle, clock=lambda: 0.5)
    assert counts.offered == 10
    assert spy.states[-1].position_m[2] == 10.0  # the forced final flush logged the latest
    assert not spy.closed  # the caller closes the view


def test_run_viewer_over_a_callable_until_stop():
    spy = SpyView()
    throttle = ThrottledView(spy)
    queue = [_state("cf1", 0.0, 1.0), None, None, _command("cf1", 0.1)]
    time_s = [0.0]

    def pull():
        time_s[0] += 0.01
        if not queue:
            raise StopIteration
        return queue.pop(0)

    counts = run_viewer(pull, throttle, clock=lambda: time_s[0])
    assert counts.offered == 2 and not queue
    calls = []
    run_viewer(
        lambda: None,
        ThrottledView(SpyView()),
        lambda: 0.0,
        stop=lambda: calls.append(1) or len(calls) > 3,
    )
    assert len(calls) == 4


def test_synthetic_flight_through_the_throttle_into_a_file(tmp_path):
    vehicles = ("cf1", "cf2", "cf3")
    view = FlightView.open(SceneSpec(vehicles), "throttled", "save", tmp_path / "t.rrd")
    throttle = ThrottledView(view, rate_hz=30.0, series_rate_hz=5.0)
    msgs = list(flight_messages(vehicles, 2.0))
    clock = iter([m.t_s for m in msgs] + [math.inf])
    counts = run_viewer(msgs, throttle, clock=lambda: next(clock))
    throttle.close()
    assert counts.offered == len(msgs)
    rec = read_recording(tmp_path / "t.rrd")
    for name in vehicles:
        assert 55 <= rec.rows[paths.vehicle(name)] <= 61  # ~30 Hz over 2 s, not 120 Hz
        assert rec.rows[paths.THRUST.path(name)] == 800  # every 400 Hz sample
        assert rec.rows[paths.prediction(name)] == rec.rows[paths.vehicle(name)]
    assert rec.rows[paths.EVENTS] >= 3  # take-off, warn, back to ok


def test_an_off_view_ignores_everything(tmp_path):
    view = FlightView.open(SceneSpec(("cf1",)), "off", "off")
    throttle = ThrottledView(view)
    throttle.offer(_state("cf1", 0.0, 1.0))
    assert throttle.flush(0.0) == 0 and throttle.counts.ignored == 1
    throttle.close()


def test_controller_diagnostics_is_frozen():
    d = ControllerDiagnostics(0.0, "cf1")
    with pytest.raises(AttributeError):
        d.vehicle = "cf2"


def test_bus_diagnostics_and_flight_phases():
    spy = SpyView()
    throttle = ThrottledView(spy)
    plan = np.column_stack([np.arange(21) * 0.01, np.zeros(21), np.ones(21)]).ravel()
    throttle.offer(
        ControlDiagnostics(
            t_s=0.5,
            seq=1,
            vehicle="cf2",
            a_model_m_s2=(0.0, 0.0, -1.5),
            a_sigma_m_s2=(0.0, 0.1, -0.2),
            plan_positions_m=plan,
            solve_ms=1.2,
            status="ok",
        )
    )
    throttle.offer(FlightPhase(t_s=0.0, seq=0, phase="takeoff", reference_start_t_s=0.0, reason=""))
    throttle.offer(FlightPhase(t_s=0.1, seq=1, phase="takeoff", reference_start_t_s=0.0, reason=""))
    throttle.offer(
        FlightPhase(t_s=0.6, seq=2, phase="abort", reference_start_t_s=0.0, reason="radio_a died")
    )
    throttle.flush(0.0)
    ((vehicle, t_s, states),) = spy.predictions
    assert vehicle == "cf2" and t_s == 0.5 and states.shape == (21, 3)
    assert states[-1, 0] == pytest.approx(0.2)
    assert spy.series[(paths.A_MODEL.name, "cf2")][0][1] == [(0.0, 0.0, -1.5)]
    assert spy.series[(paths.L1.name, "cf2")][0][1] == [(0.0, 0.1, -0.2)]
    assert [(e.source, e.kind) for e in spy.events] == [
        ("launcher", "phase_takeoff"),
        ("launcher", "phase_abort"),
    ]
    assert spy.events[1].detail == "takeoff -> abort: radio_a died"
