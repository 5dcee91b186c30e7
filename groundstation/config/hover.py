"""Can the formation hover? The thrust each vehicle needs in its slot under the downwash of
every vehicle above it, checked against its controller's thrust bound at config load.

A vehicle in a stack carries its weight plus the DW model's force of every vehicle above it
within the interaction range (KNODE-DW paper section II-A, eq. 1 of the paper: the pair forces
summed), all hovering level in their start slots, with the constant set its controller uses
(``controllers.<vehicle>.downwash_set`` or ``downwash_file``). It must also keep
``formation.thrust_margin_m_s2`` of upward acceleration in reserve:

    m (g + margin) - F_dw,z  <=  thrust_max_n

A formation that fails is a config error naming the lowest vehicle that cannot hover and the
tightest uniform scaling of the slots' heights that would (``tightest_height_scale``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from groundstation.config.flight import FlightConfig
from models import params
from models.downwash import team_wrench_np
from models.params import DownwashParams
from models.schema import ConfigError

MAX_SCALE = 8.0  # the widest scaling of the slot heights searched for a hovering stack


def hover_thrust_n(
    positions: np.ndarray,
    masses: Sequence[float],
    dw: Sequence[DownwashParams],
    gravity: float,
    margin_m_s2: float = 0.0,
) -> np.ndarray:
    """Thrust [N] each vehicle needs to hover level at ``positions`` (N, 3) [m, world] under
    the others' downwash (vehicle i with constant set ``dw[i]``), with ``margin_m_s2`` of
    upward acceleration to spare."""
    positions = np.asarray(positions, dtype=float)
    n = len(positions)
    level = np.broadcast_to(np.eye(3), (n, 3, 3))
    still = np.zeros((n, 3))
    need = np.asarray(masses, dtype=float) * (gravity + margin_m_s2)
    for i, p in enumerate(dw):
        force, _ = team_wrench_np(positions, still, level, p)
        need[i] -= force[i, 2]
    return need


def tightest_height_scale(
    slots: np.ndarray,
    masses: Sequence[float],
    dw: Sequence[DownwashParams],
    gravity: float,
    margin_m_s2: float,
    thrust_max_n: Sequence[float],
    tolerance: float = 1e-3,
    lowest: float = 1.0,
) -> float:
    """Smallest factor s >= ``lowest`` by which the slots' heights about their mean can be
    scaled so that every vehicle hovers with its margin (inf if none up to MAX_SCALE), by
    bisection to ``tolerance`` in s. Above a body length apart the DW force falls with the
    distance, so a wider stack needs less thrust."""
    slots = np.asarray(slots, dtype=float)
    mean_z = slots[:, 2].mean()

    def hovers(s: float) -> bool:
        scaled = slots.copy()
        scaled[:, 2] = mean_z + s * (slots[:, 2] - mean_z)
        need = hover_thrust_n(scaled, masses, dw, gravity, margin_m_s2)
        return bool(np.all(need <= np.asarray(thrust_max_n, dtype=float)))

    if hovers(lowest):
        return lowest
    if not hovers(MAX_SCALE):
        return float("inf")
    lo, hi = lowest, MAX_SCALE
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if hovers(mid) else (mid, hi)
    return hi


def tightest_istack_spacing(
    n: int,
    mass_kg: float,
    thrust_max_n: float,
    margin_m_s2: float,
    dw: DownwashParams,
    gravity: float,
) -> float:
    """The smallest uniform vertical spacing [m] (at least a body length) of an n-vehicle
    I-stack of identical vehicles in which every vehicle hovers with its margin."""
    body = params.crazyflie().body_length_m
    slots = np.array([[0.0, 0.0, body * k] for k in range(n)])
    scale = tightest_height_scale(
        slots, [mass_kg] * n, [dw] * n, gravity, margin_m_s2, [thrust_max_n] * n, 1e-4
    )
    return body * scale


def check_hover(cfg: FlightConfig, file: Path, tables: set[str], gravity: float) -> None:
    """Raise a ConfigError when a vehicle cannot hover in its slot with the margin."""
    names = list(cfg.vehicles)
    if len(names) < 2:
        return
    slots = np.array([cfg.start_position(v) for v in names])
    masses = [cfg.vehicles[v].mass_kg for v in names]
    dw = [cfg.controllers[v].downwash_params() for v in names]
    bound = np.array([cfg.controllers[v].thrust_max_n for v in names])
    margin = cfg.formation.thrust_margin_m_s2
    need = hover_thrust_n(slots, masses, dw, gravity, margin)
    short = [i for i in np.argsort(slots[:, 2]) if need[i] > bound[i]]
    if not short:
        return
    i = short[0]
    name = names[i]
    scale = tightest_height_scale(slots, masses, dw, gravity, margin, bound)
    key = f"controllers.{name if name in tables else 'default'}.thrust_max_n"
    raise ConfigError(
        file,
        f"formation.slots.{name}",
        f"{name} needs {need[i]:.3f} N to hover under the downwash above it with "
        f"formation.thrust_margin_m_s2 = {margin:g} in reserve, above {key} = {bound[i]:g} N: "
        + _advice(scale, slots),
    )


def _advice(scale: float, slots: np.ndarray) -> str:
    if not np.isfinite(scale):
        return "no spacing of these slots hovers"
    gaps = np.diff(np.sort(slots[:, 2]))
    smallest = float(gaps[gaps > 1e-9].min()) if np.any(gaps > 1e-9) else 0.0
    return (
        f"widen the slots' heights by {scale:.2f}x (smallest vertical gap "
        f"{smallest * scale:.3f} m) or spread them horizontally"
    )
