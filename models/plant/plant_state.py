"""The plant's evolving state: one read-only array and its layout."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from models.plant.layout import GUST_CHANNELS, A, H, U, Z


@dataclass(frozen=True)
class PlantState:
    """Everything that evolves, in one read-only array; ``step`` returns a new state.

    ``data`` holds, for n vehicles and in this order, ``z`` (n, layout.Z.width: rigid body,
    rotors, firmware), ``u`` (n, layout.U.width: the pending setpoint and the held user
    wrench), ``aero`` (n, layout.A.width: the held compiled wrench), ``gusts`` (n*n*3 pair
    turbulence) and ``hl`` (n, layout.H.width: the onboard high-level commanders); the
    properties are views. ``rng`` is the random generator's state.
    """

    step: int
    t_s: float
    n: int
    data: np.ndarray
    rng: dict
    collisions: frozenset[tuple[int, int]]

    @property
    def z(self) -> np.ndarray:
        return self.data[segments(self.n)["z"]].reshape(self.n, Z.width)

    @property
    def u(self) -> np.ndarray:
        return self.data[segments(self.n)["u"]].reshape(self.n, U.width)

    @property
    def aero(self) -> np.ndarray:
        return self.data[segments(self.n)["aero"]].reshape(self.n, A.width)

    @property
    def gusts(self) -> np.ndarray:
        return self.data[segments(self.n)["gusts"]]

    @property
    def hl(self) -> np.ndarray:
        return self.data[segments(self.n)["hl"]].reshape(self.n, H.width)


@cache
def segments(n: int) -> dict[str, slice]:
    """Slices of z, u, aero, gusts, hl (and all) in the data array of n vehicles."""
    sizes = {"z": n * Z.width, "u": n * U.width, "aero": n * A.width}
    sizes["gusts"] = n * n * GUST_CHANNELS
    sizes["hl"] = n * H.width
    out, start = {}, 0
    for name, size in sizes.items():
        out[name] = slice(start, start + size)
        start += size
    out["all"] = slice(0, start)
    return out


def frozen(arr: np.ndarray) -> np.ndarray:
    """Mark an array read-only and return it."""
    arr.setflags(write=False)
    return arr
