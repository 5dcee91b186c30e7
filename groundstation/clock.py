"""Injected clocks: the flight clock every process of one flight shares, and a simulated one.

The flight clock reads seconds since the flight's epoch. On one host every process reads the
same system-wide monotonic clock (Linux CLOCK_MONOTONIC), so the launcher picks the epoch
(a ``time.monotonic()`` value) and hands it to every child: their ``t_s`` stamps are then
directly comparable. A process on another machine cannot share that clock: it uses the wall
clock (``time.time()``, NTP-synchronised) with a wall epoch instead (``WallClock``).

The pure core never reads a clock: the shell reads one of these and passes the time in.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """Seconds on the flight clock, and a way to wait for a later reading."""

    def now(self) -> float: ...

    def sleep_until(self, t_s: float) -> None: ...


class MonotonicClock:
    """Flight time from the host's monotonic clock: ``time.monotonic() - epoch_s`` [s]."""

    def __init__(self, epoch_s: float | None = None) -> None:
        self.epoch_s = time.monotonic() if epoch_s is None else float(epoch_s)

    def now(self) -> float:
        return time.monotonic() - self.epoch_s

    def sleep_until(self, t_s: float) -> None:
        remaining = t_s - self.now()
        if remaining > 0.0:
            time.sleep(remaining)


class WallClock(MonotonicClock):
    """Flight time from the wall clock, for processes on several machines: ``time.time() -
    epoch_s`` [s]; as good as the machines' clock synchronisation."""

    def __init__(self, epoch_s: float | None = None) -> None:
        self.epoch_s = time.time() if epoch_s is None else float(epoch_s)

    def now(self) -> float:
        return time.time() - self.epoch_s


class SimulatedClock:
    """A clock that only moves when told to (tests, the in-process simulation)."""

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = float(t_s)

    def now(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> None:
        if dt_s < 0.0:
            raise ValueError(f"a clock cannot go back ({dt_s} s)")
        self.t_s += dt_s

    def sleep_until(self, t_s: float) -> None:
        self.t_s = max(self.t_s, float(t_s))


def make_clock(kind: str, epoch_s: float | None) -> MonotonicClock:
    """The flight clock ``kind`` ("monotonic" or "wall") from ``epoch_s`` (None: now)."""
    if kind == "monotonic":
        return MonotonicClock(epoch_s)
    if kind == "wall":
        return WallClock(epoch_s)
    raise ValueError(f"unknown clock {kind!r}: monotonic or wall")
