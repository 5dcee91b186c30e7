"""A synthetic flight as a time-ordered message stream, for tests, benchmarks and a demo.

Vehicles hold a vertical stack 0.2 m apart around z = 1 m and move along +x at 0.4 m/s,
bobbing by a few centimetres; the supervisor warns once. No physics: only plausible values.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from groundstation.messages import (
    Command,
    FlightEvent,
    Heartbeat,
    LinkStats,
    Message,
    Reference,
    TimingStats,
    VehicleState,
    Verdict,
)
from groundstation.viz.throttle import ControllerDiagnostics

BOB_M = 0.02
"""Amplitude of each vehicle's z offset from its reference [m] (z error = BOB_M sin(...))."""


def reference_position(index: int, t_s: float) -> tuple[float, float, float]:
    return (0.4 * t_s, 0.0, 1.2 - 0.2 * index)


def position(index: int, t_s: float) -> tuple[float, float, float]:
    x, y, z = reference_position(index, t_s)
    return (x, y, z + BOB_M * math.sin(2.0 * math.pi * t_s + index))


def flight_messages(
    vehicles: Sequence[str] = ("cf1", "cf2", "cf3"),
    duration_s: float = 2.0,
    state_rate_hz: float = 120.0,
    command_rate_hz: float = 400.0,
    horizon_steps: int = 20,
) -> Iterator[Message | ControllerDiagnostics]:
    """Messages of a flight in time order: states, references, commands, timing, controller
    diagnostics, link stats (10 Hz), verdicts (50 Hz, one warn at half time), heartbeats
    (10 Hz) and a take-off event."""
    ticks: list[tuple[float, int, str]] = []
    for kind, rate in (
        ("state", state_rate_hz),
        ("control", command_rate_hz),
        ("link", 10.0),
        ("verdict", 50.0),
    ):
        n = int(round(duration_s * rate))
        ticks += [(k / rate, k, kind) for k in range(n)]
    ticks.sort(key=lambda item: item[0])
    yield FlightEvent(t_s=0.0, seq=0, source="launcher", kind="takeoff", vehicle="", detail="")
    for t, k, kind in ticks:
        if kind == "verdict":
            warn = abs(t - duration_s / 2) < 0.05
            yield Verdict(
                t_s=t,
                seq=k,
                level="warn" if warn else "ok",
                reasons=("separation cf1-cf2",) if warn else (),
                valid_for_s=0.1,
            )
            if k % 5 == 0:
                yield Heartbeat(t_s=t, seq=k, process="supervisor", state="flying")
            continue
        for i, name in enumerate(vehicles):
            yield from _vehicle_messages(kind, name, i, t, k, horizon_steps)


def _vehicle_messages(
    kind: str, name: str, i: int, t: float, k: int, horizon: int
) -> Iterator[Message | ControllerDiagnostics]:
    if kind == "state":
        half = 0.05 * math.sin(t + i)
        yield VehicleState(
            t_s=t,
            seq=k,
            vehicle=name,
            source="mocap",
            position_m=position(i, t),
            velocity_m_s=(0.4, 0.0, 0.0),
            quaternion_xyzw=(math.sin(half), 0.0, 0.0, math.cos(half)),
            body_rates_rad_s=(0.0, 0.0, 0.0),
            valid=True,
        )
    elif kind == "control":
        yield Reference(
            t_s=t,
            seq=k,
            vehicle=name,
            position_m=reference_position(i, t),
            velocity_m_s=(0.4, 0.0, 0.0),
            yaw_rad=0.0,
        )
        yield Command(
            t_s=t,
            seq=k,
            vehicle=name,
            thrust_n=0.334 + 0.01 * math.sin(t),
            body_rates_rad_s=(0.0, 0.0, 0.0),
            status="ok",
            state_t_s=t,
        )
        yield TimingStats(
            t_s=t,
            seq=k,
            process="radio",
            vehicle=name,
            period_ms=2.5,
            solve_ms=1.0 + 0.2 * i,
            late_ticks=k // 200,
            mocap_to_command_ms=1.5,
            status="ok",
        )
        steps = np.arange(horizon + 1)[:, None] * 0.05
        plan = np.zeros((horizon + 1, 10))
        plan[:, 0:3] = np.asarray(position(i, t)) + steps * np.array([0.4, 0.0, 0.0])
        plan[:, 9] = 1.0
        yield ControllerDiagnostics(
            t_s=t, vehicle=name, predicted_states=plan, l1_estimate=np.array([0.0, 0.0, -0.3 * i])
        )
    elif kind == "link":
        sent = k * 40
        yield LinkStats(
            t_s=t,
            seq=k,
            radio="radio",
            vehicle=name,
            sent=sent,
            acked=sent - k,
            lost=k,
            latency_ms=2.0,
        )
