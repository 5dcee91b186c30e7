"""Typed plant settings (the ``[plant]`` table of the config). Owned by the plant package."""

from __future__ import annotations

from dataclasses import dataclass

from models.schema import bounded


@dataclass(frozen=True)
class PlantSettings:
    """Simulated-world settings. Rates in Hz, times in s, noise as standard deviations."""

    seed: int = bounded(0, ge=0)
    physics_rate_hz: float = bounded(1000.0, ge=100.0, le=20000.0)
    downwash_set: str = "truth"
