"""ThrottledView: cheap ``offer`` at any rate, rerun logging only in ``flush`` at a bounded rate.

- 3D streams (state, reference, MPC prediction) keep the **latest** value per vehicle; a
  flush logs them at most ``rate_hz`` times a second and forgets them.
- Time series keep **every** sample (up to ``max_samples`` per series between flushes) and
  are sent as columns (one ``send_columns`` per series) at most ``series_rate_hz`` times a
  second, so a solve-time spike between two 3D frames is not lost. With
  ``keep_series_history=False`` a series keeps only its latest sample too.
- Changes of verdict level, command status, process state and flight phase become text
  events, so a short STOP between two flushes still shows. Events are kept (up to
  ``max_events``), never merged.

``offer`` only touches dicts and lists (a few microseconds); nothing here reads a clock:
``flush(now_s)`` is given the time (any monotonic seconds) by its caller.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.messages import (
    Command,
    ControlDiagnostics,
    FlightEvent,
    FlightPhase,
    Heartbeat,
    LinkStats,
    Message,
    Reference,
    TimingStats,
    VehicleState,
    Verdict,
)
from groundstation.viz import samples
from groundstation.viz.paths import Series
from groundstation.viz.view import FlightView


@dataclass
class ThrottleCounts:
    """What the throttle did since it was created."""

    offered: int = 0
    ignored: int = 0
    flushes: int = 0
    series_flushes: int = 0
    logged_items: int = 0
    dropped_samples: int = 0
    dropped_events: int = 0


@dataclass(frozen=True)
class ControllerDiagnostics:
    """A controller's per-step diagnostics as plain arrays (what the viewer draws of them).

    ``predicted_states``: the MPC plan (N+1, 10) [p m, v m/s, q xyzw], world frame;
    ``l1_estimate``: the L1 disturbance estimate (3,) [m/s^2, world]. Either may be None.
    """

    t_s: float
    vehicle: str
    predicted_states: np.ndarray | None = None
    l1_estimate: np.ndarray | None = None


class _Buffer:
    __slots__ = ("series", "key", "t", "values")

    def __init__(self, series: Series, key: str) -> None:
        self.series, self.key = series, key
        self.t: list[float] = []
        self.values: list[tuple[float, ...]] = []


class ThrottledView:
    """Rate-bounded front of a :class:`FlightView` (see the module docstring)."""

    def __init__(
        self,
        view: FlightView,
        rate_hz: float = 30.0,
        series_rate_hz: float = 5.0,
        *,
        keep_series_history: bool = True,
        max_samples: int = 20_000,
        max_events: int = 1_000,
    ) -> None:
        if not (rate_hz > 0.0 and series_rate_hz > 0.0):
            raise ValueError("rates must be positive")
        self.view = view
        self.period_s = 1.0 / rate_hz
        self.series_period_s = 1.0 / series_rate_hz
        self.keep_series_history = keep_series_history
        self.max_samples = max_samples
        self.counts = ThrottleCounts()
        self._states: dict[str, VehicleState] = {}
        self._references: dict[str, Reference] = {}
        self._predictions: dict[str, tuple[float, np.ndarray]] = {}
        self._buffers: dict[tuple[str, str], _Buffer] = {}
        self._events: deque[FlightEvent] = deque()
        self._max_events = max_events
        self._z_ref: dict[str, float] = {}
        self._last_value: dict[tuple[str, str], str] = {}
        self._next_flush = -math.inf
        self._next_series = -math.inf
        self._handlers: dict[type, Callable[[Any], None]] = {
            VehicleState: self._state,
            Reference: self._reference,
            Command: self._command,
            TimingStats: self._add_samples(samples.timing_samples),
            LinkStats: self._add_samples(samples.link_samples),
            Verdict: self._verdict,
            Heartbeat: self._heartbeat,
            FlightEvent: self._event,
            ControllerDiagnostics: self._diagnostics,
            ControlDiagnostics: self._control_diagnostics,
            FlightPhase: self._phase,
        }
        if not view.enabled:
            self._handlers.clear()

    # --- offer: dicts and lists only ------------------------------------------------------

    def offer(self, msg: Message | ControllerDiagnostics) -> None:
        """Take a bus message or controller diagnostics; other types are counted and ignored
        (so is everything when the view is off)."""
        self.counts.offered += 1
        handler = self._handlers.get(type(msg))
        if handler is None:
            self.counts.ignored += 1
            return
        handler(msg)

    def offer_diagnostics(
        self,
        vehicle: str,
        t_s: float,
        predicted_states: np.ndarray | None = None,
        l1_estimate: np.ndarray | None = None,
    ) -> None:
        """A controller's MPC plan (N+1, >=3) [p first, m, W] (copied, latest kept) and L1
        estimate (3,) [m/s^2, W] (every sample kept); see :class:`ControllerDiagnostics`."""
        self.offer(ControllerDiagnostics(t_s, vehicle, predicted_states, l1_estimate))

    def _diagnostics(self, d: ControllerDiagnostics) -> None:
        if d.predicted_states is not None:
            self._predictions[d.vehicle] = (d.t_s, np.array(d.predicted_states, dtype=float))
        if d.l1_estimate is not None:
            self._append(samples.l1_samples(d.vehicle, d.t_s, d.l1_estimate))

    def _control_diagnostics(self, msg: ControlDiagnostics) -> None:
        if msg.plan_positions_m:
            plan = np.asarray(msg.plan_positions_m, dtype=float).reshape(-1, 3)
            self._predictions[msg.vehicle] = (msg.t_s, plan)
        self._append(samples.diagnostics_samples(msg))

    def _phase(self, msg: FlightPhase) -> None:
        self._transition("phase", "", msg.phase, msg.t_s, "", msg.reason)

    def _append(self, items: list[samples.Sample]) -> None:
        for series, key, t_s, values in items:
            buf = self._buffers.get((series.name, key))
            if buf is None:
                buf = self._buffers[(series.name, key)] = _Buffer(series, key)
            if not self.keep_series_history:
                buf.t.clear()
                buf.values.clear()
            elif len(buf.t) >= self.max_samples:
                self.counts.dropped_samples += 1
                continue
            buf.t.append(t_s)
            buf.values.append(values)

    def _add_samples(self, extract: Callable[[Any], list[samples.Sample]]):
        return lambda msg: self._append(extract(msg))

    def _state(self, msg: VehicleState) -> None:
        self._states[msg.vehicle] = msg
        self._append(samples.state_samples(msg, self._z_ref.get(msg.vehicle)))

    def _reference(self, msg: Reference) -> None:
        self._references[msg.vehicle] = msg
        self._z_ref[msg.vehicle] = msg.position_m[2]

    def _command(self, msg: Command) -> None:
        self._append(samples.command_samples(msg))
        self._transition("command", msg.vehicle, msg.status, msg.t_s, "ok")

    def _verdict(self, msg: Verdict) -> None:
        self._append(samples.verdict_samples(msg))
        self._transition("verdict", "", msg.level, msg.t_s, "ok", "; ".join(msg.reasons))

    def _heartbeat(self, msg: Heartbeat) -> None:
        self._transition("process", msg.process, msg.state, msg.t_s, "")

    def _event(self, msg: FlightEvent) -> None:
        if len(self._events) >= self._max_events:
            self.counts.dropped_events += 1
            return
        self._events.append(msg)

    def _transition(
        self, what: str, key: str, value: str, t_s: float, initial: str, why: str = ""
    ) -> None:
        before = self._last_value.get((what, key), initial)
        if value == before:
            return
        self._last_value[(what, key)] = value
        detail = f"{before or 'none'} -> {value}" + (f": {why}" if why else "")
        vehicle = key if what == "command" else ""
        source = {"process": key, "phase": "launcher"}.get(what, "viewer")
        self._event(
            FlightEvent(
                t_s=t_s,
                seq=0,
                source=source,
                kind=f"{what}_{value}",
                vehicle=vehicle,
                detail=detail,
            )
        )

    # --- flush: the only place that logs -------------------------------------------------

    def due(self, now_s: float) -> bool:
        """True when a flush at ``now_s`` would log something (3D or series)."""
        return now_s >= self._next_flush or now_s >= self._next_series

    def flush(self, now_s: float, force: bool = False) -> int:
        """Log what is due at ``now_s`` [s]; returns the number of items logged (0: not due)."""
        logged = 0
        if force or now_s >= self._next_flush:
            self._next_flush = now_s + self.period_s
            self.counts.flushes += 1
            logged += self._flush_scene()
        if force or now_s >= self._next_series:
            self._next_series = now_s + self.series_period_s
            self.counts.series_flushes += 1
            logged += self._flush_series()
        self.counts.logged_items += logged
        return logged

    def _flush_scene(self) -> int:
        view = self.view
        n = len(self._references) + len(self._states) + len(self._predictions)
        for msg in self._references.values():
            view.log_reference(msg)
        for msg in self._states.values():
            view.log_state(msg, series=False)
        for vehicle, (t_s, states) in self._predictions.items():
            view.log_prediction(vehicle, t_s, states)
        self._references.clear()
        self._states.clear()
        self._predictions.clear()
        while self._events:
            view.log_event(self._events.popleft())
            n += 1
        return n

    def _flush_series(self) -> int:
        n = 0
        for buf in self._buffers.values():
            if buf.t:
                self.view.log_series_columns(buf.series, buf.key, buf.t, buf.values)
                buf.t, buf.values = [], []
                n += 1
        return n

    def close(self) -> None:
        """Log everything still pending, then close the view (the recording is complete)."""
        self.flush(math.inf, force=True)
        self.view.close()
