"""Quaternion kinematics for quaternions ``[qx, qy, qz, qw]`` (scalar last), B -> W.

The formulas are written once on components (plain arithmetic, so they accept numpy arrays
and casadi symbols alike); ``*_np`` and ``*_ca`` only stack the components.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def rotation_components(q):
    """Rows of R(q) (body to world) as a 3x3 nested tuple of components."""
    qx, qy, qz, qw = q
    return (
        (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)),
        (2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)),
        (2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)),
    )


def body_z_components(q):
    """Third column of R(q): the body z axis in the world frame."""
    qx, qy, qz, qw = q
    return (2 * (qx * qz + qy * qw), 2 * (qy * qz - qx * qw), 1 - 2 * (qx * qx + qy * qy))


def quat_derivative_components(q, w):
    """q_dot = 1/2 G(q)^T w (paper eq. 2) for body rates w = (wx, wy, wz) in rad/s."""
    qx, qy, qz, qw = q
    wx, wy, wz = w
    return (
        0.5 * (qw * wx - qz * wy + qy * wz),
        0.5 * (qz * wx + qw * wy - qx * wz),
        0.5 * (-qy * wx + qx * wy + qw * wz),
        0.5 * (-qx * wx - qy * wy - qz * wz),
    )


def _unstack(a: np.ndarray):
    return tuple(a[..., i] for i in range(a.shape[-1]))


def rotation_np(q: np.ndarray) -> np.ndarray:
    """R(q) for quaternions of shape (..., 4) -> (..., 3, 3)."""
    rows = rotation_components(_unstack(np.asarray(q, dtype=float)))
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def rotation_ca(q) -> ca.SX:
    """R(q) for a casadi 4-vector -> 3x3."""
    rows = rotation_components([q[i] for i in range(4)])
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def quat_multiply_components(a, b):
    """Hamilton product a * b of xyzw quaternions, as a 4-tuple of components."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_multiply_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of xyzw quaternions, shapes (..., 4)."""
    return np.stack(
        quat_multiply_components(
            _unstack(np.asarray(a, dtype=float)), _unstack(np.asarray(b, dtype=float))
        ),
        axis=-1,
    )


def quat_from_rotvec_np(rv: np.ndarray) -> np.ndarray:
    """Quaternion (xyzw) of a rotation vector (axis * angle, rad), shape (..., 3)."""
    rv = np.asarray(rv, dtype=float)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle -> 1/2 as angle -> 0
    scale = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-12), 0.5)
    return np.concatenate([rv * scale, np.cos(half)], axis=-1)


def quat_from_yaw_np(yaw: float) -> np.ndarray:
    """Quaternion (xyzw) of a rotation by ``yaw`` rad about world z."""
    return np.array([0.0, 0.0, np.sin(0.5 * yaw), np.cos(0.5 * yaw)])


def tilt_angle_np(q: np.ndarray) -> np.ndarray:
    """Angle between body z and world z [rad], shape (...,)."""
    zz = body_z_components(_unstack(np.asarray(q, dtype=float)))[2]
    return np.arccos(np.clip(zz, -1.0, 1.0))


IDENTITY_QUAT = np.array([0.0, 0.0, 0.0, 1.0])
