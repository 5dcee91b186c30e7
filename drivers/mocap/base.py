"""The motion-capture edge, shaped like libmotioncapture (PyPI ``motioncapture``).

A source has ``wait_for_next_frame(timeout_s) -> bool`` and, after a frame, ``rigid_bodies``:
name -> body with ``.position`` (3, world, m) and ``.rotation`` with ``.w .x .y .z``, exactly as
libmotioncapture gives them (scalar FIRST). An occluded body is missing. ``frame_time_s`` is
the flight time the frame describes when the source knows it, else when it was received.

:func:`pose_xyzw` is the one place where the scalar-first rotation becomes the project's
``[qx, qy, qz, qw]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class MocapError(RuntimeError):
    """A source that cannot connect or has failed."""


@dataclass(frozen=True)
class Quaternion:
    """libmotioncapture's rotation: scalar first."""

    w: float
    x: float
    y: float
    z: float


@dataclass(frozen=True)
class RigidBody:
    name: str
    position: np.ndarray
    rotation: Quaternion


class MocapSource(Protocol):
    rigid_bodies: dict
    frame_time_s: float

    def wait_for_next_frame(self, timeout_s: float) -> bool:
        """Block until the next frame (True) or ``timeout_s`` passes (False)."""

    def close(self) -> None: ...


def pose_xyzw(body) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """(position [m], quaternion [qx, qy, qz, qw]) of a libmotioncapture-shaped body."""
    p = body.position
    r = body.rotation
    return (float(p[0]), float(p[1]), float(p[2])), (
        float(r.x),
        float(r.y),
        float(r.z),
        float(r.w),
    )


def body_from_xyzw(name: str, position, q_xyzw) -> RigidBody:
    """A libmotioncapture-shaped body from a position and an xyzw quaternion."""
    qx, qy, qz, qw = (float(c) for c in q_xyzw)
    return RigidBody(name, np.asarray(position, dtype=float), Quaternion(qw, qx, qy, qz))
