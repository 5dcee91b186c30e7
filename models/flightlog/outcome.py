"""What a flight did, from the plant truth in its log (states of source ``plant``): where the
vehicles ended, how close two came, how high one climbed, how hard one hit the floor.

Used by the fault matrix (tools/fault_matrix.py, tests/faults/) and the process tests.
Positions in the world frame [m], z up; speeds [m/s]; times on the flight clock [s].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.flightlog.reader import FlightLog, read_flight_log

FLOOR_BAND_M = 0.03  # a vehicle this close to the floor is touching down


def truth(log: FlightLog | str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Plant truth per vehicle: (times (n,), states (n, 13))."""
    if not isinstance(log, FlightLog):
        log = read_flight_log(log)
    return {v: log.states(v, "plant") for v in log.vehicles() if "plant" in log.sources(v)}


def final_heights(tracks) -> dict[str, float]:
    """Each vehicle's last height [m]."""
    return {v: float(x[-1, 2]) for v, (_, x) in tracks.items()}


def heights_at(tracks, t_s: float) -> dict[str, float]:
    """Each vehicle's height at the last sample at or before ``t_s`` [m]."""
    return {v: float(x[t <= t_s, 2][-1]) if np.any(t <= t_s) else float(x[0, 2])
            for v, (t, x) in tracks.items()}  # fmt: skip


def highest_after(tracks, t_s: float) -> dict[str, float]:
    """Each vehicle's greatest height after ``t_s`` [m] (its height then if none after)."""
    out = {}
    for v, (t, x) in tracks.items():
        after = x[t >= t_s, 2]
        out[v] = float(np.max(after)) if after.size else float(x[-1, 2])
    return out


def worst_climb(tracks, t_s: float) -> float:
    """The largest rise of a vehicle above its height at ``t_s`` after ``t_s`` [m]."""
    start, top = heights_at(tracks, t_s), highest_after(tracks, t_s)
    return max(top[v] - start[v] for v in tracks)


def closest_approach(tracks, after_s: float = 0.0) -> float:
    """The smallest distance between two vehicle centres after ``after_s`` [m] (samples of
    one capture are compared; the plant's own collision event fires only under 0.05 m)."""
    names = sorted(tracks)
    best = np.inf
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            (ta, pa), (tb, pb) = tracks[a], tracks[b]
            n = min(len(ta), len(tb))
            keep = ta[:n] >= after_s
            if keep.any():
                gaps = np.linalg.norm(pa[:n][keep, :3] - pb[:n][keep, :3], axis=1)
                best = min(best, float(np.min(gaps)))
    return best


def worst_impact_speed(tracks, floors: dict[str, float] | None = None) -> float:
    """The largest downward speed of a vehicle within FLOOR_BAND_M of its floor [m/s]."""
    worst = 0.0
    for v, (_, x) in tracks.items():
        floor = (floors or {}).get(v, 0.0)
        low = x[:, 2] < floor + FLOOR_BAND_M
        if low.any():
            worst = max(worst, float(np.max(-x[low, 5])))
    return worst


def on_the_floor(tracks, floors: dict[str, float] | None = None, tol_m: float = 0.05) -> bool:
    """Every vehicle's last height within ``tol_m`` of its floor."""
    return all(h < (floors or {}).get(v, 0.0) + tol_m for v, h in final_heights(tracks).items())
