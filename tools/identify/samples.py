"""Vertical-acceleration residuals of logged flights in downwash (tools.identify.fit's input).

The flights are resampled and cut to samples below a source by the KNODE-DW dataset builder
(tools.knode.dataset.flight_samples: a common grid of period dt, the interval-average applied
thrust through the ground's nominal actuator, samples with a nonzero pair gate above 0.25 m).
Per interval [t_k, t_k + dt] of a lower vehicle:

    accel = (v_z(t_k + dt) - v_z(t_k)) / dt - (T_avg / m) mean(R_33) + g

with T_avg the applied collective thrust [N] (the logged command in newtons through the
ground's thrust map, taken as known) and R_33 the z component of the body z axis at the
interval's ends; the DW model is evaluated at the interval's midpoint (the sources carried
by half a step at their velocity). States are those of ``source`` ("mocap": what a lab has).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models import params
from models.flightlog import META_FILE, FlightLogError, read_flight_log
from tools.identify.fit import VerticalSamples
from tools.knode.dataset import MIN_ALTITUDE_M, ActuatorModel, flight_samples

DEFAULT_DT_S = 0.02


class SampleError(ValueError):
    """A flight directory that gives no samples (the message names it and says why)."""


def _r33(q: np.ndarray) -> np.ndarray:
    return 1.0 - 2.0 * (q[..., 0] ** 2 + q[..., 1] ** 2)


def vertical_samples(
    directories: list[str | Path],
    dt: float = DEFAULT_DT_S,
    source: str = "mocap",
    min_altitude_m: float = MIN_ALTITUDE_M,
    actuator: ActuatorModel | None = None,
) -> tuple[VerticalSamples, dict[str, int]]:
    """Samples of every flight (in order) and the number each flight gave; a directory that is
    not a flight log or has no ``source`` states raises SampleError, as do flights that give
    no downwash samples at all."""
    g = params.environment().gravity_m_s2
    parts, counts = [], {}
    for d in directories:
        d = Path(d)
        if not d.is_dir():
            raise SampleError(f"{d}: not a directory")
        if not (d / META_FILE).is_file() and not any(d.glob("*.csv")):
            raise SampleError(f"{d}: not a flight log (no {META_FILE}, no stream files)")
        try:
            log = read_flight_log(d)
        except FlightLogError as exc:
            raise SampleError(str(exc)) from None
        if not any(source in log.sources(v) for v in log.vehicles()):
            raise SampleError(f"{d}: no {source!r} states in this flight log")
        try:
            s = flight_samples(log, dt, source, min_altitude_m=min_altitude_m, actuator=actuator)
        except ValueError as exc:  # a vehicle without ``source`` states
            raise SampleError(str(exc)) from None
        counts[str(d)] = 0 if s is None else len(s)
        if s is not None:
            parts.append(s)
    if not parts:
        raise SampleError(
            f"no downwash samples (no vehicle below another above {min_altitude_m} m) in "
            + ", ".join(str(d) for d in directories)
        )
    return _assemble(parts, dt, g), counts


def _assemble(parts, dt: float, g: float) -> VerticalSamples:
    k = max(p.top_p.shape[1] for p in parts)
    cols: dict[str, list] = {n: [] for n in VerticalSamples.__dataclass_fields__}
    segment0 = 0
    for s in parts:
        for v in np.unique(s.vehicle):
            rows = np.flatnonzero(s.vehicle == v)
            t = s.t[rows]
            breaks = np.r_[0, np.cumsum(np.diff(t) > 1.5 * dt)]
            cols["segment"].append(segment0 + breaks)
            segment0 += int(breaks[-1]) + 1
            x0, x1, u = s.x0[rows], s.x1[rows], s.u[rows]
            measured = (x1[:, 5] - x0[:, 5]) / dt
            nominal = u[:, 0] / s.mass[rows] * 0.5 * (_r33(x0[:, 6:10]) + _r33(x1[:, 6:10])) - g
            pad = k - s.top_p.shape[1]
            top_p = s.top_p[rows] + 0.5 * dt * s.top_v[rows]
            cols["t"].append(t)
            cols["p_low"].append(0.5 * (x0[:, 0:3] + x1[:, 0:3]))
            cols["v_low"].append(0.5 * (x0[:, 3:6] + x1[:, 3:6]))
            cols["top_p"].append(np.pad(top_p, ((0, 0), (0, pad), (0, 0))))
            q = np.pad(s.top_q[rows], ((0, 0), (0, pad), (0, 0)))
            q[:, s.top_q.shape[1] :, 3] = 1.0
            cols["top_q"].append(q)
            cols["top_mask"].append(np.pad(s.top_mask[rows], ((0, 0), (0, pad))))
            cols["mass"].append(s.mass[rows])
            cols["accel"].append(measured - nominal)
    return VerticalSamples(**{n: np.concatenate(v) for n, v in cols.items()})
