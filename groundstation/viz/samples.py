"""Messages to time-series samples: which scalars each message contributes (pure, no rerun).

A sample is ``(series, key, t_s, values)``: the quantity, the series key (vehicle name, or
process name for a process-wide figure), the flight time [s] and a tuple of floats (one per
component of the series). Unmeasured values (NaN) yield no sample.
"""

from __future__ import annotations

import math

import numpy as np

from groundstation.messages import (
    Command,
    ControlDiagnostics,
    LinkStats,
    TimingStats,
    VehicleState,
    Verdict,
)
from groundstation.viz import paths
from groundstation.viz.paths import Series

Sample = tuple[Series, str, float, tuple[float, ...]]


def state_samples(msg: VehicleState, z_ref_m: float | None) -> list[Sample]:
    """z error [m] of a state against the vehicle's latest reference height (if any)."""
    if z_ref_m is None:
        return []
    return [(paths.Z_ERROR, msg.vehicle, msg.t_s, (msg.position_m[2] - z_ref_m,))]


def command_samples(msg: Command) -> list[Sample]:
    """Commanded collective thrust [N]."""
    return [(paths.THRUST, msg.vehicle, msg.t_s, (msg.thrust_n,))]


def timing_samples(msg: TimingStats) -> list[Sample]:
    """Solve time and mocap-to-command latency [ms], late ticks (cumulative count)."""
    key = msg.vehicle or msg.process
    out: list[Sample] = [
        (paths.SOLVE, key, msg.t_s, (msg.solve_ms,)),
        (paths.LATE_TICKS, key, msg.t_s, (float(msg.late_ticks),)),
    ]
    if not math.isnan(msg.mocap_to_command_ms):
        out.append((paths.LATENCY, key, msg.t_s, (msg.mocap_to_command_ms,)))
    return out


def link_samples(msg: LinkStats) -> list[Sample]:
    """Radio link latency [ms] (once measured) and packets lost (cumulative)."""
    out: list[Sample] = [(paths.LINK_LOST, msg.vehicle, msg.t_s, (float(msg.lost),))]
    if not math.isnan(msg.latency_ms):
        out.append((paths.LINK_LATENCY, msg.vehicle, msg.t_s, (msg.latency_ms,)))
    return out


def verdict_samples(msg: Verdict) -> list[Sample]:
    """Verdict level as a number (paths.VERDICT_LEVELS)."""
    level = float(paths.VERDICT_LEVELS[msg.level])
    return [(paths.VERDICT, paths.VERDICT_KEY, msg.t_s, (level,))]


def l1_samples(vehicle: str, t_s: float, estimate) -> list[Sample]:
    """The L1 disturbance estimate (3,), world frame [m/s^2]; none if any part is not finite."""
    est = tuple(map(float, np.ravel(estimate)))
    if len(est) != 3:
        raise ValueError(f"L1 estimate must hold 3 numbers, got {len(est)}")
    if not all(map(math.isfinite, est)):
        return []
    return [(paths.L1, vehicle, float(t_s), est)]


def diagnostics_samples(msg: ControlDiagnostics) -> list[Sample]:
    """The L1 estimate and the modelled interaction acceleration of a controller step."""
    return [
        (paths.L1, msg.vehicle, msg.t_s, msg.a_sigma_m_s2),
        (paths.A_MODEL, msg.vehicle, msg.t_s, msg.a_model_m_s2),
    ]
