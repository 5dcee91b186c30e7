"""Faults for the in-process simulation (groundstation.sim): the rows of the fault matrix that
need no processes, injected at the edges the real faults hit.

- ``mocap_dropout``: no frame reaches the ground station (every body, or ``vehicle``'s);
- ``occlusion``: ``vehicle``'s body is missing from the frames;
- ``pose_jump``: ``vehicle``'s body is reported ``amount`` metres higher (z) than it is;
- ``swap``: the bodies of ``vehicle`` and ``other`` trade places in the frames;
- ``packet_loss``: each setpoint to ``vehicle`` is lost with probability ``amount`` (1: all);
- ``nan``: ``vehicle``'s controller steps on a non-finite state (a NaN estimate);
- ``overrun``: ``vehicle``'s solver overruns its deadline (every step late, reported at
  ``amount`` x the command period);
- ``tumble``: a torque of ``amount`` N m about world x on ``vehicle``'s body;
- ``stall``: ``vehicle``'s controller sends nothing (a stopped controller process: no command
  reaches its link guard, no timing reaches the supervisor).

Each fault is active on the flight clock in [``start_s``, ``start_s + duration_s``); mocap
faults apply by the frame's measurement time. Pure apart from the random draws of
``packet_loss`` (a generator passed in).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from models.plant.sensors import MocapFrame

KINDS = ("mocap_dropout", "occlusion", "pose_jump", "swap", "packet_loss", "nan", "overrun",
         "tumble", "stall")  # fmt: skip


@dataclass(frozen=True)
class Fault:
    """One injected fault (times on the flight clock [s])."""

    kind: str
    start_s: float
    duration_s: float
    vehicle: str = ""  # "" for mocap_dropout: every body
    amount: float = 0.0
    other: str = ""  # swap: the other body

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"fault kind {self.kind!r} is none of {', '.join(KINDS)}")
        if not (self.duration_s > 0.0 and math.isfinite(self.start_s)):
            raise ValueError(f"fault {self.kind}: needs a finite start and a duration > 0")
        if self.kind != "mocap_dropout" and not self.vehicle:
            raise ValueError(f"fault {self.kind}: names no vehicle")
        if self.kind == "swap" and not self.other:
            raise ValueError("fault swap: names no other body")

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.start_s + self.duration_s


def _active(faults: Sequence[Fault], kind: str, t_s: float) -> list[Fault]:
    return [f for f in faults if f.kind == kind and f.active(t_s)]


def seen_frame(faults: Sequence[Fault], frame: MocapFrame) -> MocapFrame:
    """The frame as the ground station receives it under the mocap faults at its stamp."""
    t = frame.t_s
    gone = set()
    for f in _active(faults, "mocap_dropout", t) + _active(faults, "occlusion", t):
        gone |= {b.name for b in frame.bodies} if not f.vehicle else {f.vehicle}
    bodies = {b.name: b for b in frame.bodies if b.name not in gone}
    for f in _active(faults, "pose_jump", t):
        if f.vehicle in bodies:
            b = bodies[f.vehicle]
            x, y, z = b.position_m
            bodies[f.vehicle] = replace(b, position_m=(x, y, z + f.amount))
    for f in _active(faults, "swap", t):
        a, b = bodies.get(f.vehicle), bodies.get(f.other)
        if a is not None and b is not None:
            bodies[f.vehicle] = replace(a, position_m=b.position_m)
            bodies[f.other] = replace(b, position_m=a.position_m)
    if (
        not gone
        and len(bodies) == len(frame.bodies)
        and all(bodies[b.name] is b for b in frame.bodies)
    ):
        return frame
    return replace(frame, bodies=tuple(bodies[b.name] for b in frame.bodies if b.name in bodies))


def command_lost(faults: Sequence[Fault], vehicle: str, t_s: float, rng) -> bool:
    """Whether the setpoint sent to ``vehicle`` at ``t_s`` is lost to a packet-loss fault."""
    return any(
        f.vehicle == vehicle and rng.random() < f.amount
        for f in _active(faults, "packet_loss", t_s)
    )


def stalled(faults: Sequence[Fault], vehicle: str, t_s: float) -> bool:
    """Whether ``vehicle``'s controller is stopped at ``t_s`` (a ``stall`` fault)."""
    return any(f.vehicle == vehicle for f in _active(faults, "stall", t_s))


class FaultyController:
    """A controller whose steps suffer ``vehicle``'s ``nan`` and ``overrun`` faults; anything
    else is the wrapped controller's. ``period_ms``: the command period (overrun reports)."""

    def __init__(self, inner, faults: Sequence[Fault], vehicle: str, period_ms: float) -> None:
        self.inner = inner
        self.faults = [f for f in faults if f.vehicle == vehicle and f.kind in ("nan", "overrun")]
        self.period_ms = period_ms

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def step(self, state, own, neighbours, t_s, reference, **kw):
        if _active(self.faults, "nan", t_s):
            own = np.full_like(np.asarray(own, dtype=float), np.nan)
        overrun = _active(self.faults, "overrun", t_s)
        if overrun:
            kw["deadline_ms"] = 0.0  # every solve is over its deadline: the fallback flies
        state, out = self.inner.step(state, own, neighbours, t_s, reference, **kw)
        if overrun:
            out = replace(out, solve_ms=max(out.solve_ms, overrun[0].amount * self.period_ms))
        return state, out


class TumbleTorque:
    """The ``tumble`` faults as an InteractionModel (models.plant.interactions): a torque
    [N m, world x] on the faulty vehicle's body while the fault is active."""

    def __init__(self, faults: Sequence[Fault], names: Sequence[str]) -> None:
        self.faults = [f for f in faults if f.kind == "tumble"]
        self.index = {n: i for i, n in enumerate(names)}

    def wrench(self, positions, velocities, rotations, thrusts, t_s):
        n = len(positions)
        torques = np.zeros((n, 3))
        for f in _active(self.faults, "tumble", t_s):
            torques[self.index[f.vehicle], 0] += f.amount
        return np.zeros((n, 3)), torques
