"""13-state rigid-body dynamics of one vehicle with rotor lag and a floor (casadi, symbolic).

State x = [p, v, q, w] (models.state): world position [m] and velocity [m/s], quaternion xyzw
(body to world), body rates [rad/s]. Rotor thrusts f (M1..M4) [N] follow their commands with a
first-order lag of time constant tau, solved exactly over a step (tau = 0: instantaneous):
f(t) = f_cmd + (f0 - f_cmd) exp(-t / tau).

    p_dot = v
    m v_dot = R e_z sum(f) - m g e_z + F_ext - R diag(c_drag) R^T v
    q_dot = 1/2 G(q)^T w
    J w_dot = tau_rotors + R^T tau_ext - w x J w

with tau_rotors = (a (-f1 - f2 + f3 + f4), a (-f1 + f2 + f3 - f4), kappa (f1 - f2 + f3 - f4))
(quad X, a the motor offset along x and y, kappa the yaw moment per newton). The step is
classical RK4 with the rotor thrusts evaluated at the stage times and the external wrench
(world frame) held; the quaternion is renormalised after it. The floor is a contact
constraint: a body that would end a step below it is put on it, stopped, and levelled
(heading kept), so resting vehicles neither sink nor slide.
"""

from __future__ import annotations

import casadi as ca

from models.plant.vehicle import VehicleSpec
from models.rotation import quat_derivative_components, rotation_ca


def rotor_thrust(f0: ca.SX, f_cmd: ca.SX, time_constant: float, t: float) -> ca.SX:
    """Rotor thrusts [N] a time t [s] after f0, tracking f_cmd with a first-order lag."""
    if time_constant <= 0.0:
        return f_cmd
    return f_cmd + (f0 - f_cmd) * float(ca.exp(-t / time_constant))


def derivative_sym(
    x: ca.SX,
    rotors: ca.SX,
    force_w: ca.SX,
    torque_w: ca.SX,
    spec: VehicleSpec,
    drag: tuple[float, ...],
    gravity: float,
) -> ca.SX:
    """x_dot (13) for rotor thrusts (4) [N] and an external world wrench [N, N m]."""
    vp = spec.params
    v, q, w = x[3:6], x[6:10], x[10:13]
    rot = rotation_ca(q)
    f1, f2, f3, f4 = rotors[0], rotors[1], rotors[2], rotors[3]
    a, kappa = spec.half_diagonal_m, vp.yaw_moment_per_thrust_m
    v_body = rot.T @ v
    drag_w = rot @ ca.vertcat(*[-drag[k] * v_body[k] for k in range(3)])
    acc = (rot[:, 2] * (f1 + f2 + f3 + f4) + force_w + drag_w) / vp.mass_kg
    acc = acc - ca.vertcat(0.0, 0.0, gravity)
    inertia = ca.DM(vp.inertia_kg_m2)
    torque = ca.vertcat(
        a * (-f1 - f2 + f3 + f4), a * (-f1 + f2 + f3 - f4), kappa * (f1 - f2 + f3 - f4)
    )
    torque = torque + rot.T @ torque_w - ca.cross(w, inertia * w)
    w_dot = torque / inertia
    q_dot = ca.vertcat(
        *quat_derivative_components([q[i] for i in range(4)], [w[i] for i in range(3)])
    )
    return ca.vertcat(v, acc, q_dot, w_dot)


def step_sym(
    x: ca.SX,
    rotors: ca.SX,
    rotor_cmd: ca.SX,
    force_w: ca.SX,
    torque_w: ca.SX,
    spec: VehicleSpec,
    time_constant: float,
    drag: tuple[float, ...],
    gravity: float,
    dt: float,
) -> tuple[ca.SX, ca.SX]:
    """One RK4 step of dt [s] -> (x_next with a unit quaternion, rotor thrusts at dt)."""

    def f(state, t):
        thrust = rotor_thrust(rotors, rotor_cmd, time_constant, t)
        return derivative_sym(state, thrust, force_w, torque_w, spec, drag, gravity)

    k1 = f(x, 0.0)
    k2 = f(x + 0.5 * dt * k1, 0.5 * dt)
    k3 = f(x + 0.5 * dt * k2, 0.5 * dt)
    k4 = f(x + dt * k3, dt)
    x_next = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    q = x_next[6:10]
    x_next = ca.vertcat(x_next[0:6], q / ca.norm_2(q), x_next[10:13])
    return x_next, rotor_thrust(rotors, rotor_cmd, time_constant, dt)


def floor_contact_sym(x: ca.SX, floor_z: float) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Apply the floor -> (x, in_contact 0/1, impact speed [m/s] when in contact)."""
    below = x[2] < floor_z
    impact = ca.if_else(below, ca.fmax(-x[5], 0.0), 0.0)
    qz, qw = x[8], x[9]
    heading = ca.sqrt(qz * qz + qw * qw)
    level = ca.if_else(
        heading > 1e-6,
        ca.vertcat(0.0, 0.0, qz / heading, qw / heading),
        ca.vertcat(0.0, 0.0, 0.0, 1.0),
    )
    rested = ca.vertcat(x[0], x[1], floor_z, ca.SX.zeros(3), level, ca.SX.zeros(3))
    return ca.if_else(below, rested, x), below, impact
