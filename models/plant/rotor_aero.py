"""Rotor aerodynamics beyond a constant thrust map: descent into the own wake, rotor drag.

Two plant families (off by default, ``[plant.descent_inflow]``, ``[plant.rotor_drag]``), each
a force on one vehicle along or across its body axes; casadi forms fused into the compiled
step, numpy forms written separately for the parity test.

- :class:`DescentInflow`: a rotor descending along its axis into its own wake loses thrust
  and fluctuates (the vortex ring state). Johnson (NASA/TP-2005-213477, "Model for Vortex
  Ring State Influence on Rotorcraft Flight Dynamics", 2005) puts the region between descent
  rates of about 0.3 and 1.5 times the hover induced velocity v_i, with the largest deficit
  near 0.8 v_i. Modelled as a mean loss of collective thrust
  dT = max_loss exp(-((mu - peak) / width)^2) T, mu = -(v . c) / v_i, v_i =
  sqrt(T / (2 rho A_rotors)), along -c (c the body z axis). The Gaussian shape, the 25 % peak
  and the 0.35 width are assumptions within Johnson's region, not fits.
- :class:`RotorDrag`: blade flapping and induced drag give a force against the velocity in
  the rotor plane proportional to the summed rotor speed (Foerster, "System Identification of
  the Crazyflie 2.0 Nano Quadrocopter", ETH Zurich 2015: F = K (sum omega) v, K =
  diag(-9.18, -9.18, -10.3) 1e-7 kg/rad; Faessler, Franchi, Scaramuzza, IEEE RA-L 2018, for
  the form). Rotor speed goes as sqrt(thrust), so F = -sqrt(T / (m g)) R diag(k) R^T v with k
  the coefficients at hover (K times ~7600 rad/s summed hover speed: 0.0070, 0.0070, 0.0078
  N per m/s). A bottom vehicle holding 1.6 x its weight under a stack has 26 % more of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca
import numpy as np

from models.params import Environment, VehicleParams
from models.plant.interactions import BodySym, CompiledInteraction
from models.plant.settings import DescentInflowSettings, RotorDragSettings

_THRUST_EPS = 1e-6  # N, keeps v_i = sqrt(T / 2 rho A) away from 0


def _rotor_area(vehicle: VehicleParams) -> float:
    return 4.0 * math.pi * vehicle.rotor_radius_m**2


def descent_loss_np(
    v, rot, thrust: float, vehicle: VehicleParams, s: DescentInflowSettings, rho: float
) -> np.ndarray:
    """Force [N, world] of the descent thrust loss on one vehicle (velocity v, R body to
    world, collective thrust [N])."""
    c = np.asarray(rot, float)[:, 2]
    t = max(thrust, 0.0)
    induced = math.sqrt((t + _THRUST_EPS) / (2.0 * rho * _rotor_area(vehicle)))
    mu = -float(np.dot(v, c)) / induced
    loss = s.max_loss * math.exp(-(((mu - s.peak_ratio) / s.width_ratio) ** 2))
    return -loss * t * c


def rotor_drag_np(
    v, rot, thrust: float, vehicle: VehicleParams, s: RotorDragSettings, gravity: float
) -> np.ndarray:
    """Rotor drag force [N, world] on one vehicle (velocity v world, R body to world)."""
    rot = np.asarray(rot, float)
    speed = math.sqrt(max(thrust, 0.0) / (vehicle.mass_kg * gravity))
    return -speed * rot @ (np.asarray(s.at_hover_n_per_m_s) * (rot.T @ np.asarray(v, float)))


class DescentInflow(CompiledInteraction):
    """Thrust loss in descent along the rotor axis (module docstring), casadi form."""

    def __init__(
        self,
        vehicles: Sequence[VehicleParams],
        settings: DescentInflowSettings,
        environment: Environment,
    ) -> None:
        super().__init__(vehicles)
        self.settings = settings
        self.rho = environment.air_density_kg_m3

    def single_sym(self, target: BodySym) -> tuple[ca.SX, ca.SX]:
        s = self.settings
        c = target.rot[:, 2]
        t = ca.fmax(target.thrust, 0.0)
        induced = ca.sqrt((t + _THRUST_EPS) / (2.0 * self.rho * _rotor_area(target.params)))
        mu = -ca.dot(target.v, c) / induced
        loss = s.max_loss * ca.exp(-(((mu - s.peak_ratio) / s.width_ratio) ** 2))
        return -loss * t * c, ca.SX.zeros(3)


class RotorDrag(CompiledInteraction):
    """Rotor drag growing with rotor speed (module docstring), casadi form."""

    def __init__(
        self, vehicles: Sequence[VehicleParams], settings: RotorDragSettings, gravity: float
    ) -> None:
        super().__init__(vehicles)
        self.settings = settings
        self.gravity = gravity

    def single_sym(self, target: BodySym) -> tuple[ca.SX, ca.SX]:
        k = ca.DM(self.settings.at_hover_n_per_m_s)
        weight = target.params.mass_kg * self.gravity
        speed = ca.sqrt(ca.fmax(target.thrust, 0.0) / weight)
        rot = target.rot
        return -speed * (rot @ (k * (rot.T @ target.v))), ca.SX.zeros(3)
