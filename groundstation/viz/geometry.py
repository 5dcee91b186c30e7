"""Shapes drawn in the 3D view, as numpy arrays (no rerun here).

Body-frame shapes (B: x forward, z up through the rotor discs, metres) are drawn below the
vehicle's attitude entity, so they turn with it; world-frame shapes are in W (z up, metres).
"""

from __future__ import annotations

import math

import numpy as np

from models.params import DownwashParams

PALETTE: tuple[tuple[int, int, int], ...] = (
    (230, 75, 60),
    (60, 140, 230),
    (70, 190, 90),
    (240, 170, 40),
    (160, 90, 210),
    (40, 190, 190),
    (220, 90, 170),
    (140, 140, 140),
)


def color_of(index: int, alpha: int = 255) -> tuple[int, int, int, int]:
    """RGBA colour of the vehicle with this position in the vehicle list (cycles)."""
    return (*PALETTE[index % len(PALETTE)], alpha)


def jet_half_width_m(depth_m: np.ndarray | float, params: DownwashParams) -> np.ndarray:
    """Radius at which the jet speed is half its centreline value, at a depth below the source.

    From the Bauersfeld profile of models/downwash.py: the speed halves where
    r / lambda = S (z / lambda - z0), so r = S (z - z0 lambda) [m].
    """
    lam = params.length_scale_m
    depth = np.maximum(np.asarray(depth_m, dtype=float), 0.0)
    return params.drag.spread * (depth - params.jet.z0 * lam)


def downwash_cone(
    params: DownwashParams, depth_m: float = 0.6, rings: int = 4, sides: int = 16
) -> list[np.ndarray]:
    """Wireframe of the jet's half-speed surface below a vehicle, in its body frame.

    Returns line strips (each (k, 3)): ``rings`` circles from the rotor plane down to
    ``depth_m`` along -z_B, and ``sides`` / 2 generator lines joining them.
    """
    if depth_m <= 0.0:
        raise ValueError(f"downwash depth must be positive, got {depth_m}")
    depths = np.linspace(0.0, depth_m, rings)
    radii = jet_half_width_m(depths, params)
    angle = np.linspace(0.0, 2.0 * math.pi, sides + 1)
    unit = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    strips = [
        np.column_stack([r * unit, np.full(sides + 1, -d)])
        for d, r in zip(depths, radii, strict=True)
    ]
    for k in range(0, sides, 2):
        strips.append(np.column_stack([np.outer(radii, unit[k]), -depths]))
    return strips


def body_arms(body_length_m: float) -> dict[str, np.ndarray]:
    """Boxes3D fields of an X-frame quadrotor of ``body_length_m`` across, body frame.

    Two thin arms along the diagonals and a hub, as half sizes, centres and quaternions
    (xyzw) of each box.
    """
    half = 0.5 * body_length_m
    thick = 0.08 * body_length_m
    s = math.sin(math.pi / 8.0)
    c = math.cos(math.pi / 8.0)
    return {
        "half_sizes": np.array([[half, thick / 2, thick / 2]] * 2 + [[thick, thick, thick]]),
        "centers": np.zeros((3, 3)),
        "quaternions": np.array([[0.0, 0.0, s, c], [0.0, 0.0, -s, c], [0.0, 0.0, 0.0, 1.0]]),
    }


def body_axes(body_length_m: float) -> np.ndarray:
    """Arrow vectors of the body x (forward) and z (thrust) axes, body frame [m]."""
    return np.array([[body_length_m, 0.0, 0.0], [0.0, 0.0, body_length_m]])


def floor_box(geofence_min_m, geofence_max_m, thickness_m: float = 0.01) -> dict[str, np.ndarray]:
    """A thin box under the geofence footprint with its top at z = 0, world frame."""
    lo = np.asarray(geofence_min_m, dtype=float)
    hi = np.asarray(geofence_max_m, dtype=float)
    return {
        "centers": np.array([[(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, -thickness_m / 2]]),
        "half_sizes": np.array([[(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, thickness_m / 2]]),
    }
