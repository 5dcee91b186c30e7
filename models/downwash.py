"""The DW downwash model (KNODE-DW paper section II-A, eqs. 4-7), numpy and casadi.

For a lower vehicle at p below a source vehicle at p_top with body axes R_top = [a b c]:

- Flow frame F: e3 = -c (the jet axis, pointing away from the source), e1 the unit radial
  direction of dp = p - p_top in the plane normal to e3, e2 = e3 x e1. The stacked case
  (dp parallel to e3) is not singular here: distances are regularised,
  r = sqrt(|dp_perp|^2 + eps^2), and the disc quadrature is laid out in the source's own
  (a, b) plane, which needs no e1.
- Axial and radial coordinates z = dp . e3, r as above; lambda the body length; z~ = z/lambda.
- Jet speed (Bauersfeld), zeta = z~ - z0:
  V(z, r) = U_H (B d / zeta) / (1 + (sqrt2 - 1) (r~ / (S zeta))^2)^2
  and relative speed V_rel = V - v . e3.
- Force on the lower vehicle: F = e3 * integral over its disc A_b = pi (lambda/2)^2 of
  1/2 rho C_D V_rel |V_rel| dA, by a product rule (Gauss-Legendre in (rho/R)^2, equally spaced
  in angle). The torque about the lower vehicle's centre is the same integral of the lever arm
  cross the pressure force (numpy form, for the 13-state plant).
- Gates (paper eq. 1): the pair contributes only when the lower vehicle is below the source
  along the jet and |dp| <= alpha; both gates are C1 smoothsteps, exactly zero outside.

The pointwise physics (jet speed, drag, gates) is written once on plain arithmetic and serves
both forms; ``*_np`` functions broadcast over leading axes, ``*_ca`` build casadi expressions.
"""

from __future__ import annotations

import math
from functools import cache
from typing import NamedTuple

import casadi as ca
import numpy as np

from models.params import DownwashParams, QuadratureParams
from models.rotation import rotation_ca

_SQRT2_M1 = math.sqrt(2.0) - 1.0
_SPEED_EPS = 1e-3  # m/s, regularises |V_rel| in V_rel |V_rel|


# --- pointwise physics, one source for both forms -------------------------------------------


def _relu(x):
    return 0.5 * (x + abs(x))


def smoothstep(x):
    """C1 step: 0 for x <= 0, 1 for x >= 1, 3x^2 - 2x^3 between."""
    c = _relu(x)
    c = 0.5 * (c + 1.0 - abs(c - 1.0))  # min(c, 1)
    return c * c * (3.0 - 2.0 * c)


def jet_speed(z, r, p: DownwashParams):
    """Jet speed [m/s] at axial distance z >= 0 and radial distance r [m] from the source."""
    lam = p.length_scale_m
    zeta = _relu(z) / lam - p.jet.z0
    centre = p.jet.hover_induced_velocity_m_s * p.jet.b_d / zeta
    ratio = (r / lam) / (p.drag.spread * zeta)
    spread = 1.0 + _SQRT2_M1 * ratio * ratio
    return centre / (spread * spread)


def drag_pressure(z, r, v_axial, p: DownwashParams, jet_scale=1.0):
    """Drag per unit disc area along e3 [N/m^2] at a point of the lower disc; ``jet_scale``
    multiplies the jet speed (1 for a hovering source)."""
    v_rel = jet_scale * jet_speed(z, r, p) - v_axial
    return (
        0.5
        * p.air_density_kg_m3
        * p.drag.drag_coefficient
        * v_rel
        * (v_rel * v_rel + _SPEED_EPS**2) ** 0.5
    )


def gate(z, dist, p: DownwashParams):
    """Product of the below-the-source and within-alpha gates, in [0, 1]."""
    g = p.gates
    return smoothstep(z / g.axial_blend_m) * smoothstep((g.range_alpha_m - dist) / g.range_blend_m)


@cache
def disc_quadrature(q: QuadratureParams, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (K, 2) in the source's (a, b) plane and area weights (K,) summing to pi R^2."""
    s, w = np.polynomial.legendre.leggauss(q.n_radial)
    s = 0.5 * (s + 1.0)
    w = 0.5 * w
    rho = radius_m * np.sqrt(s)
    points, weights = [], []
    for i in range(q.n_radial):
        phi = 2.0 * np.pi * (np.arange(q.n_angle) + 0.5 * (i % 2)) / q.n_angle
        points.append(np.stack([rho[i] * np.cos(phi), rho[i] * np.sin(phi)], axis=-1))
        weights.append(np.full(q.n_angle, np.pi * radius_m**2 * w[i] / q.n_angle))
    return np.concatenate(points), np.concatenate(weights)


# --- numpy form -----------------------------------------------------------------------------


class FlowFrameNp(NamedTuple):
    """Flow-frame quantities of a pair, numpy arrays with leading axes (...)."""

    z: np.ndarray  # axial distance below the source along e3 [m]
    r: np.ndarray  # regularised radial distance from the jet axis [m]
    v_axial: np.ndarray  # lower vehicle's velocity along e3 (v_z^F) [m/s]
    e1: np.ndarray  # (..., 3) radial unit vector (world), -> 0 on the axis
    e3: np.ndarray  # (..., 3) jet axis (world)
    xa: np.ndarray  # dp . a [m]
    xb: np.ndarray  # dp . b [m]
    gate: np.ndarray  # pair gate in [0, 1]


def flow_frame_np(p_low, v_low, p_top, rot_top, p: DownwashParams) -> FlowFrameNp:
    """Flow frame of (lower, source) pairs; rot_top (..., 3, 3) is the source's R (B -> W)."""
    eps = p.gates.smoothing_m
    a, b, e3 = rot_top[..., :, 0], rot_top[..., :, 1], -rot_top[..., :, 2]
    dp = np.asarray(p_low, dtype=float) - p_top
    z = np.sum(dp * e3, axis=-1)
    xa = np.sum(dp * a, axis=-1)
    xb = np.sum(dp * b, axis=-1)
    r = np.sqrt(xa * xa + xb * xb + eps * eps)
    e1 = (xa[..., None] * a + xb[..., None] * b) / r[..., None]
    dist = np.sqrt(np.sum(dp * dp, axis=-1) + eps * eps)
    v_axial = np.sum(np.asarray(v_low, dtype=float) * e3, axis=-1)
    return FlowFrameNp(z, r, v_axial, e1, e3, xa, xb, gate(z, dist, p))


def pair_wrench_np(p_low, v_low, p_top, rot_top, p: DownwashParams):
    """Force and torque [N, N m] (world frame) of the source's jet on the lower vehicle."""
    ff = flow_frame_np(p_low, v_low, p_top, rot_top, p)
    pts, w = disc_quadrature(p.quadrature, p.disc_radius_m)
    eps = p.gates.smoothing_m
    ra = ff.xa[..., None] + pts[:, 0]
    rb = ff.xb[..., None] + pts[:, 1]
    r = np.sqrt(ra * ra + rb * rb + eps * eps)
    pw = drag_pressure(ff.z[..., None], r, ff.v_axial[..., None], p) * w * ff.gate[..., None]
    force = np.sum(pw, axis=-1)[..., None] * ff.e3
    # lever arm o = oa a + ob b; a x e3 = b and b x e3 = -a for a right-handed [a b c].
    a, b = rot_top[..., :, 0], rot_top[..., :, 1]
    torque = (
        np.sum(pw * pts[:, 0], axis=-1)[..., None] * b
        - np.sum(pw * pts[:, 1], axis=-1)[..., None] * a
    )
    return force, torque


def pair_force_np(p_low, v_low, p_top, rot_top, p: DownwashParams) -> np.ndarray:
    """Force [N] (world frame) of the source's jet on the lower vehicle."""
    return pair_wrench_np(p_low, v_low, p_top, rot_top, p)[0]


def team_wrench_np(positions, velocities, rotations, p: DownwashParams):
    """Downwash force and torque on each of N vehicles from all the others (paper eq. 1).

    positions, velocities (N, 3); rotations (N, 3, 3). Returns forces, torques (N, 3), world.
    """
    positions = np.asarray(positions, dtype=float)
    n = positions.shape[0]
    low_p = np.broadcast_to(positions[:, None, :], (n, n, 3))
    low_v = np.broadcast_to(np.asarray(velocities, dtype=float)[:, None, :], (n, n, 3))
    top_p = np.broadcast_to(positions[None, :, :], (n, n, 3))
    top_r = np.broadcast_to(np.asarray(rotations, dtype=float)[None], (n, n, 3, 3))
    force, torque = pair_wrench_np(low_p, low_v, top_p, top_r, p)
    off_diag = (1.0 - np.eye(n))[..., None]
    return np.sum(force * off_diag, axis=1), np.sum(torque * off_diag, axis=1)


# --- casadi form ----------------------------------------------------------------------------


class FlowFrameCa(NamedTuple):
    z: ca.SX
    r: ca.SX
    v_axial: ca.SX
    e1: ca.SX
    e3: ca.SX
    xa: ca.SX
    xb: ca.SX
    gate: ca.SX


def flow_frame_ca(p_low, v_low, p_top, q_top, p: DownwashParams) -> FlowFrameCa:
    """Flow frame of one pair; q_top is the source's quaternion (xyzw)."""
    eps = p.gates.smoothing_m
    rot = rotation_ca(q_top)
    a, b, e3 = rot[:, 0], rot[:, 1], -rot[:, 2]
    dp = p_low - p_top
    z = ca.dot(dp, e3)
    xa = ca.dot(dp, a)
    xb = ca.dot(dp, b)
    r = ca.sqrt(xa * xa + xb * xb + eps * eps)
    e1 = (xa * a + xb * b) / r
    dist = ca.sqrt(ca.dot(dp, dp) + eps * eps)
    v_axial = ca.dot(v_low, e3)
    return FlowFrameCa(z, r, v_axial, e1, e3, xa, xb, gate(z, dist, p))


def pair_force_ca(p_low, v_low, p_top, q_top, p: DownwashParams):
    """Force [N] (world frame, casadi 3-vector) of the source's jet on the lower vehicle."""
    ff = flow_frame_ca(p_low, v_low, p_top, q_top, p)
    pts, w = disc_quadrature(p.quadrature, p.disc_radius_m)
    eps = p.gates.smoothing_m
    total = 0
    for (oa, ob), wk in zip(pts, w, strict=True):
        ra = ff.xa + float(oa)
        rb = ff.xb + float(ob)
        r = ca.sqrt(ra * ra + rb * rb + eps * eps)
        total = total + float(wk) * drag_pressure(ff.z, r, ff.v_axial, p)
    return ff.gate * total * ff.e3
