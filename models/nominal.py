"""Nominal quadrotor model f_nom of the paper (eq. 2): thrust and body-rate inputs.

State x = [p, v, q] (10, world frame, quaternion xyzw), input u = [thrust N, wx, wy, wz rad/s].

    p_dot = v
    v_dot = -g e_z + (u_thrust / m) R(q) e_z + a_ext
    q_dot = 1/2 G(q)^T w

``a_ext`` (world frame, m/s^2) is where the downwash term f_d, the learned residual and the L1
estimate f_sigma enter (paper eq. 7); it defaults to zero.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from models.rotation import body_z_components, quat_derivative_components
from models.state import BODY_RATES, QUAT, THRUST, VEL


def _terms(q, thrust, w, mass: float, gravity: float):
    zb = body_z_components(q)
    scale = thrust / mass
    acc = (scale * zb[0], scale * zb[1], scale * zb[2] - gravity)
    return acc, quat_derivative_components(q, w)


def f_nom_np(
    x: np.ndarray, u: np.ndarray, mass: float, gravity: float, a_ext: np.ndarray | None = None
) -> np.ndarray:
    """x_dot for states (..., 10) and inputs (..., 4); a_ext broadcast to (..., 3)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    q = tuple(x[..., QUAT][..., i] for i in range(4))
    w = tuple(u[..., BODY_RATES][..., i] for i in range(3))
    acc, dq = _terms(q, u[..., THRUST], w, mass, gravity)
    acc = np.stack(acc, axis=-1)
    if a_ext is not None:
        acc = acc + a_ext
    return np.concatenate([x[..., VEL], acc, np.stack(dq, axis=-1)], axis=-1)


def f_nom_ca(x, u, mass: float, gravity: float, a_ext=None):
    """x_dot as a casadi 10-vector for casadi x (10) and u (4); a_ext a 3-vector or None."""
    q = [x[QUAT.start + i] for i in range(4)]
    w = [u[BODY_RATES.start + i] for i in range(3)]
    acc, dq = _terms(q, u[THRUST], w, mass, gravity)
    acc = ca.vertcat(*acc)
    if a_ext is not None:
        acc = acc + a_ext
    return ca.vertcat(x[VEL], acc, *dq)


def hover_thrust(mass: float, gravity: float) -> float:
    """Collective thrust that balances gravity [N]."""
    return mass * gravity
