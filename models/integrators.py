"""Fixed-step integrators, written on plain arithmetic so they serve numpy and casadi alike."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def rk4(f: Callable[[Any, Any], Any], x: Any, u: Any, dt: float) -> Any:
    """One classical Runge-Kutta step of x_dot = f(x, u) with u held over [0, dt]."""
    k1 = f(x, u)
    k2 = f(x + 0.5 * dt * k1, u)
    k3 = f(x + 0.5 * dt * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
