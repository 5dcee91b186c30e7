"""Interaction forces between vehicles and with the floor: the plug-in interface and built-ins.

Any object with a ``wrench`` method of the :class:`InteractionModel` protocol can be given to
the plant; the plant adds the wrenches of all its models to the rigid-body dynamics, evaluated
at ``aero_rate_hz`` and held in between. Everything is in the world frame, one row per vehicle.

The built-in models (:class:`TruthDownwash`, :class:`BelowInteraction`, :class:`GroundEffect`)
implement the same protocol and, in addition, a casadi form (:class:`CompiledInteraction`) that
the plant fuses into its compiled step; their numpy ``wrench`` evaluates that same casadi form,
so both are one piece of physics. Pairwise models are modulated by the plant's turbulence
(see :func:`team_wrench_sym`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np

from models.downwash import disc_quadrature, drag_pressure, gate, smoothstep
from models.params import DownwashParams, Environment, VehicleParams
from models.plant.settings import BelowInteractionSettings, GroundEffectSettings

_SPEED_EPS = 1e-3  # m/s, regularises |V_rel| in V_rel |V_rel| (as models.downwash)
_LENGTH_EPS = 1e-4  # m, regularises distances under a square root


@runtime_checkable
class InteractionModel(Protocol):
    """A user-supplied interaction force model.

    ``wrench(positions, velocities, rotations, thrusts, t_s) -> (forces, torques)``:
    positions, velocities (N, 3) world [m, m/s]; rotations (N, 3, 3) body to world; thrusts
    (N,) collective rotor thrust [N]; t_s simulated time [s]. Returns forces (N, 3) [N] and
    torques (N, 3) [N m] on each vehicle, world frame, about its centre of mass. Must be a
    pure function of its arguments (the plant calls it at ``aero_rate_hz``); non-finite
    outputs are replaced by zero and reported as an event.
    """

    def wrench(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        rotations: np.ndarray,
        thrusts: np.ndarray,
        t_s: float,
    ) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class BodySym:
    """One vehicle's symbolic quantities: position, velocity (world), R (body to world), thrust."""

    p: ca.SX
    v: ca.SX
    rot: ca.SX
    thrust: ca.SX
    params: VehicleParams


class CompiledInteraction:
    """Base of the interaction models that have a casadi form.

    Subclasses override :meth:`pair_sym` (force and torque on ``target`` caused by ``other``)
    and/or :meth:`single_sym` (on ``target`` alone). ``gust`` is (axial, lateral) intensity:
    how strongly the plant's pair turbulence modulates the pair terms.
    """

    def __init__(self, vehicles: Sequence[VehicleParams], gust: tuple[float, float] = (0, 0)):
        self.vehicles = tuple(vehicles)
        self.gust = (float(gust[0]), float(gust[1]))
        self._team: ca.Function | None = None

    def pair_sym(self, target: BodySym, other: BodySym) -> tuple[ca.SX, ca.SX] | None:
        return None

    def single_sym(self, target: BodySym) -> tuple[ca.SX, ca.SX] | None:
        return None

    def wrench(self, positions, velocities, rotations, thrusts, t_s):
        """The mean wrench (no turbulence) in numpy, evaluated through the casadi form."""
        if self._team is None:
            self._team = _team_function([self], self.vehicles)
        n = len(self.vehicles)
        rot = np.asarray(rotations, dtype=float).reshape(n, 9)
        out = self._team(
            np.asarray(positions, dtype=float).ravel(),
            np.asarray(velocities, dtype=float).ravel(),
            rot.ravel(),
            np.asarray(thrusts, dtype=float).ravel(),
        )
        return np.asarray(out[0]).reshape(n, 3), np.asarray(out[1]).reshape(n, 3)


def team_wrench_sym(
    models: Sequence[CompiledInteraction], bodies: Sequence[BodySym], gusts: ca.SX | None
) -> list[tuple[ca.SX, ca.SX]]:
    """Sum of the models' wrenches on each body; gusts (N*N*3 unit OU values) or None.

    A pair term F, tau of a model with gust (ga, gl) becomes, with the pair's gust values
    (a, lx, ly): F max(0, 1 + ga a) + gl |F| (lx, ly, 0) and tau max(0, 1 + ga a).
    """
    n = len(bodies)
    result = []
    for i, target in enumerate(bodies):
        force, torque = ca.SX.zeros(3), ca.SX.zeros(3)
        for model in models:
            single = model.single_sym(target)
            if single is not None:
                force, torque = force + single[0], torque + single[1]
            for j, other in enumerate(bodies):
                if i == j:
                    continue
                pair = model.pair_sym(target, other)
                if pair is None:
                    continue
                f, t = pair
                if gusts is not None and (model.gust[0] > 0 or model.gust[1] > 0):
                    k = 3 * (i * n + j)
                    scale = ca.fmax(0.0, 1.0 + model.gust[0] * gusts[k])
                    size = ca.sqrt(ca.dot(f, f) + 1e-18)
                    lateral = ca.vertcat(gusts[k + 1], gusts[k + 2], 0.0)
                    f = f * scale + model.gust[1] * size * lateral
                    t = t * scale
                force, torque = force + f, torque + t
        result.append((force, torque))
    return result


def _team_function(
    models: Sequence[CompiledInteraction], vehicles: Sequence[VehicleParams]
) -> ca.Function:
    n = len(vehicles)
    p, v = ca.SX.sym("p", 3 * n), ca.SX.sym("v", 3 * n)
    r, t = ca.SX.sym("r", 9 * n), ca.SX.sym("t", n)
    bodies = [
        BodySym(p[3 * i : 3 * i + 3], v[3 * i : 3 * i + 3], _rot(r[9 * i : 9 * i + 9]), t[i], vp)
        for i, vp in enumerate(vehicles)
    ]
    wrenches = team_wrench_sym(models, bodies, None)
    forces = ca.vertcat(*[w[0] for w in wrenches])
    torques = ca.vertcat(*[w[1] for w in wrenches])
    return ca.Function("team_wrench", [p, v, r, t], [forces, torques])


def _rot(flat_row_major: ca.SX) -> ca.SX:
    return ca.reshape(flat_row_major, 3, 3).T


def _relu(x):
    return 0.5 * (x + ca.fabs(x))


class TruthDownwash(CompiledInteraction):
    """The DW model of models.downwash (force and torque over the disc), truth constants.

    With ``scale_with_thrust`` the source's jet speed is scaled by sqrt(T / (m g)).
    """

    def __init__(
        self,
        vehicles: Sequence[VehicleParams],
        params: DownwashParams,
        environment: Environment,
        scale_with_thrust: bool = True,
        gust: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        super().__init__(vehicles, gust)
        self.params = params
        self.gravity = environment.gravity_m_s2
        self.scale_with_thrust = scale_with_thrust

    def pair_sym(self, target: BodySym, other: BodySym) -> tuple[ca.SX, ca.SX]:
        p = self.params
        a, b, e3 = other.rot[:, 0], other.rot[:, 1], -other.rot[:, 2]
        dp = target.p - other.p
        z, xa, xb = ca.dot(dp, e3), ca.dot(dp, a), ca.dot(dp, b)
        dist = ca.sqrt(ca.dot(dp, dp) + p.gates.smoothing_m**2)
        v_axial = ca.dot(target.v, e3)
        scale = 1.0
        if self.scale_with_thrust:
            # Capped at hover: a source pushing harder than its weight is re-accelerating the
            # jet of the vehicles above it, whose momentum their own jets already carry
            # (momentum flux below a stack ~ the stack's weight); uncapped, a stack's jets
            # would be counted twice.
            hover = other.params.mass_kg * self.gravity
            scale = ca.sqrt(ca.fmin(_relu(other.thrust) / hover, 1.0))
        pts, weights = disc_quadrature(p.quadrature, p.disc_radius_m)
        total, moment_a, moment_b = 0.0, 0.0, 0.0
        for (oa, ob), wk in zip(pts, weights, strict=True):
            ra, rb = xa + float(oa), xb + float(ob)
            r = ca.sqrt(ra * ra + rb * rb + p.gates.smoothing_m**2)
            pressure = drag_pressure(z, r, v_axial, p, scale)
            total += float(wk) * pressure
            moment_a += float(wk * oa) * pressure
            moment_b += float(wk * ob) * pressure
        g = gate(z, dist, p)
        return g * total * e3, g * (moment_a * b - moment_b * a)


class BelowInteraction(CompiledInteraction):
    """Suction of a lower vehicle's rotor intake on the vehicle above it (settings docstring).

    target is the upper vehicle, other the lower one. Force only (no torque).
    """

    def __init__(
        self,
        vehicles: Sequence[VehicleParams],
        settings: BelowInteractionSettings,
        environment: Environment,
        gust: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        super().__init__(vehicles, gust)
        self.settings = settings
        self.rho = environment.air_density_kg_m3

    def pair_sym(self, target: BodySym, other: BodySym) -> tuple[ca.SX, ca.SX]:
        s = self.settings
        dp = target.p - other.p
        d = ca.sqrt(ca.dot(dp, dp) + _LENGTH_EPS**2)
        height = ca.dot(dp, other.rot[:, 2])
        rotor_area = 4.0 * math.pi * other.params.rotor_radius_m**2
        induced = ca.sqrt(_relu(other.thrust) / (2.0 * self.rho * rotor_area))
        w = induced * (1.0 - d / ca.sqrt(d * d + s.intake_radius_m**2))
        w = w * smoothstep(height / s.axial_blend_m) * smoothstep((s.range_m - d) / s.axial_blend_m)
        toward_low = -dp / d
        c_up = target.rot[:, 2]
        w_axial = _relu(w * ca.dot(toward_low, -c_up))
        thrust_loss = _relu(target.thrust) * w_axial / s.pitch_speed_m_s
        body_area = math.pi * (0.5 * target.params.body_length_m) ** 2
        drag = 0.5 * self.rho * s.drag_coefficient * body_area * w * w
        return -thrust_loss * c_up + drag * toward_low, ca.SX.zeros(3)


class GroundEffect(CompiledInteraction):
    """Cheeseman-Bennett ground effect on each vehicle's thrust, along its body z."""

    def __init__(
        self,
        vehicles: Sequence[VehicleParams],
        settings: GroundEffectSettings,
        floor_height_m: float,
    ) -> None:
        super().__init__(vehicles)
        self.settings = settings
        self.floor_height_m = floor_height_m

    def single_sym(self, target: BodySym) -> tuple[ca.SX, ca.SX]:
        s = self.settings
        height = ca.fmax(target.p[2] - self.floor_height_m + s.rotor_height_m, 1e-3)
        ratio = (target.params.rotor_radius_m / (4.0 * height)) ** 2
        gain = 1.0 / (1.0 - ca.fmin(ratio, 1.0 - 1.0 / s.max_gain))
        return _relu(target.thrust) * (gain - 1.0) * target.rot[:, 2], ca.SX.zeros(3)
