"""Reading the plant truth of a flight's log for the process tests."""

import numpy as np

from models.flightlog import read_flight_log


def truth(report):
    """Plant truth per vehicle: (times, positions (n, 3))."""
    log = read_flight_log(report.run_dir)
    out = {}
    for v in log.vehicles():
        t, x = log.states(v, "plant")
        out[v] = (t, x[:, :3])
    return out


def final_heights(report) -> dict[str, float]:
    return {v: float(p[-1, 2]) for v, (_, p) in truth(report).items()}


def highest_after(report, t_s: float) -> dict[str, float]:
    return {v: float(np.max(p[t >= t_s, 2])) for v, (t, p) in truth(report).items()}
