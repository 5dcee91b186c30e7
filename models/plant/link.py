"""The radio command link as a pure model: latency, jitter, loss; first in, first out.

An item sent at t is lost with ``loss_probability``; otherwise it arrives at
max(t + latency + jitter |n|, arrival of the item sent before it), n standard normal, so
packets never overtake each other (a radio sends them in order). Seeded, deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from models.plant.settings import RadioSettings


@dataclass(frozen=True)
class InFlight:
    """One item on its way: sent at ``send_s``, arriving at ``arrive_s`` [s]."""

    send_s: float
    arrive_s: float
    item: Any


@dataclass(frozen=True)
class ChannelState:
    """Items in flight (in arrival order), counters, and the generator state."""

    in_flight: tuple[InFlight, ...]
    last_arrival_s: float
    sent: int
    lost: int
    delivered: int
    rng: dict


class CommandChannel:
    """One radio link (e.g. to one vehicle). ``stream`` separates the streams of one seed."""

    def __init__(self, settings: RadioSettings, seed: int = 0, stream: int = 0) -> None:
        self.settings = settings
        self.seed = seed
        self.stream = stream
        self._rng = np.random.Generator(np.random.PCG64(0))

    def initial_state(self) -> ChannelState:
        rng = np.random.Generator(np.random.PCG64([self.seed, 0x7261646F, self.stream]))
        return ChannelState((), -math.inf, 0, 0, 0, rng.bit_generator.state)

    def send(self, state: ChannelState, t_s: float, item: Any) -> ChannelState:
        """Put ``item`` on the link at t_s [s] (it may be lost)."""
        rng = self._rng  # scratch generator: its state comes from, and goes back to, state
        rng.bit_generator.state = state.rng
        s = self.settings
        lost = rng.random() < s.loss_probability
        delay = s.latency_s + s.jitter_s * abs(rng.standard_normal())
        if lost:
            return replace(
                state, sent=state.sent + 1, lost=state.lost + 1, rng=rng.bit_generator.state
            )
        arrive = max(t_s + delay, state.last_arrival_s)
        return replace(
            state,
            in_flight=(*state.in_flight, InFlight(t_s, arrive, item)),
            last_arrival_s=arrive,
            sent=state.sent + 1,
            rng=rng.bit_generator.state,
        )

    def deliver(self, state: ChannelState, t_now: float) -> tuple[ChannelState, list[InFlight]]:
        """Items arrived by ``t_now`` (in order), removed from the link."""
        k = 0
        while k < len(state.in_flight) and state.in_flight[k].arrive_s <= t_now + 1e-12:
            k += 1
        if k == 0:
            return state, []
        arrived = list(state.in_flight[:k])
        return replace(state, in_flight=state.in_flight[k:], delivered=state.delivered + k), arrived

    def next_arrival_s(self, state: ChannelState) -> float:
        """When the next item arrives [s] (inf when nothing is in flight)."""
        return state.in_flight[0].arrive_s if state.in_flight else math.inf
