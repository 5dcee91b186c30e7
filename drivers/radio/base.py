"""The radio-link edge: what a radio process needs from a Crazyradio (or a mock of one)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from drivers.radio.setpoint import Setpoint


class LinkError(RuntimeError):
    """A link that cannot connect or has failed."""


@dataclass(frozen=True)
class LinkCounters:
    """Counters of one vehicle's link since it opened (LinkStats carries them on the bus)."""

    sent: int = 0
    acked: int = 0
    lost: int = 0
    latency_ms: float = math.nan


class RadioLink(Protocol):
    """One radio carrying the setpoints of its vehicles (firmware units, see setpoint.py)."""

    def connect(self, timeout_s: float) -> None:
        """Open the link to every vehicle; raise LinkError when that fails in time."""

    def send_setpoint(self, vehicle: str, setpoint: Setpoint) -> None:
        """Send one setpoint to ``vehicle`` now (never blocks for long)."""

    def stats(self, vehicle: str) -> LinkCounters:
        """The vehicle's counters."""

    def close(self) -> None:
        """Stop using the link (the firmware watchdog then levels and stops the vehicles)."""
