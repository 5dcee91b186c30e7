"""The state vectors and their layout: one place for every index into a state array.

Quaternion order, everywhere in this project: ``[qx, qy, qz, qw]`` (scalar last), the paper's
order and rerun's ``xyzw``. Positions and velocities are in the world frame W (z up, metres,
m/s); body rates in the body frame B (rad/s); the quaternion rotates B into W.

- Controller state (paper, 10): ``[p(3), v(3), q(4)]``.
- Plant state (13): ``[p(3), v(3), q(4), w(3)]``, w the body rates.
- Input (4): ``[thrust N, wx, wy, wz rad/s]``.
"""

from __future__ import annotations

POS = slice(0, 3)
VEL = slice(3, 6)
QUAT = slice(6, 10)
RATES = slice(10, 13)

NX = 10
NX_PLANT = 13
NU = 4

THRUST = 0
BODY_RATES = slice(1, 4)

QW = 3  # index of the scalar part inside a quaternion
