"""A truth downwash that is not the DW model: a Gaussian round jet with a transport delay.

``[plant.downwash] model = "delayed_wake"`` replaces the DW model of models.downwash (the
Bauersfeld jet over the lower disc, the family the controllers' DW and KNODE-DW terms are built
on) by another published description of the same flow, evaluated where the air actually came
from:

- Jet (Pope, Turbulent Flows, 2000, section 5.1: the self-similar round jet; Hussein, Capp and
  George, J. Fluid Mech. 258, 1994, for the Gaussian fit of its mean profile): centreline speed
  U_c(z) = U_0 L / (z + L), L = B D (B = 5.8, the far-field decay constant; D the source's
  equal-area rotor disc diameter, the virtual origin put so that U_c(0) = U_0), and
  V(z, r) = U_c(z) exp(-ln 2 (r / r_half)^2), half-width r_half = D / 2 + S z (S = 0.094, the
  spreading rate). U_0 is the source's hover-induced velocity scaled by sqrt(min(T / m g, 1))
  (momentum theory, as the DW truth).
- Transport delay: air at axial distance z left the source t_d = integral_0^z dz' / U_c(z') =
  (z^2 / 2 + L z) / (U_0 L) ago (at most ``max_delay_s``), so the jet axis starts where the
  source was then: p_src(t - t_d) ~ p_src - v_src t_d (the source's velocity held over the
  delay; the plant's interaction models see one instant). A vehicle that moves out from under
  its neighbour keeps feeling the wake it left behind for a moment, and a lower vehicle that
  follows a moving source sits in a wake slanted backwards.
- Force on the lower vehicle: a point drag F = 1/2 rho C_D A_b V_rel |V_rel| e3 at its centre
  (A_b = pi (lambda/2)^2, C_D = 1.17 of a disc normal to the flow, Hoerner, Fluid-Dynamic Drag,
  1965, ch. 3), V_rel = V - v . e3; no torque. Gated as the DW truth: zero above the source and
  beyond ``range_m``.

The casadi form (:class:`DelayedWake`) is fused into the plant's compiled step; the numpy form
(:func:`wake_force_np`) is written separately for the parity test.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from models.downwash import smoothstep
from models.params import Environment, VehicleParams
from models.plant.interactions import BodySym, CompiledInteraction
from models.plant.settings import WakeSettings

_LN2 = math.log(2.0)
_SPEED_EPS = 1e-3  # m/s, regularises |V_rel| in V_rel |V_rel| and U_0 in the delay
_LENGTH_EPS = 1e-4  # m, regularises the radial distance under its square root


@dataclass(frozen=True)
class WakeConstants:
    """What the wake needs besides its settings: hover-induced speed [m/s], air density,
    gravity, the lower vehicle's drag area [m^2]."""

    hover_induced_m_s: float
    air_density_kg_m3: float
    gravity_m_s2: float
    body_area_m2: float


def wake_constants(
    vehicle: VehicleParams, environment: Environment, hover_induced_m_s: float
) -> WakeConstants:
    area = math.pi * (0.5 * vehicle.body_length_m) ** 2
    return WakeConstants(
        hover_induced_m_s, environment.air_density_kg_m3, environment.gravity_m_s2, area
    )


def wake_force_np(
    p_low, v_low, p_src, v_src, rot_src, thrust_src, mass_src, s: WakeSettings, c: WakeConstants
) -> np.ndarray:
    """Force [N, world] on a vehicle at p_low (velocity v_low) from a source at p_src
    (velocity v_src, rotation rot_src body to world, collective thrust [N], mass [kg])."""
    p_low, v_low = np.asarray(p_low, float), np.asarray(v_low, float)
    p_src, v_src = np.asarray(p_src, float), np.asarray(v_src, float)
    e3 = -np.asarray(rot_src, float)[:, 2]
    u0 = c.hover_induced_m_s * math.sqrt(min(max(thrust_src, 0.0) / (mass_src * c.gravity_m_s2), 1))
    length = s.decay_constant * s.source_diameter_m
    if s.transport_delay:
        z = max(float(np.dot(p_low - p_src, e3)), 0.0)
        delay = min((0.5 * z * z + length * z) / ((u0 + _SPEED_EPS) * length), s.max_delay_s)
        p_src = p_src - v_src * delay
    dp = p_low - p_src
    z = float(np.dot(dp, e3))
    radial = dp - z * e3
    r = math.sqrt(float(np.dot(radial, radial)) + _LENGTH_EPS**2)
    za = max(z, 0.0)
    centre = u0 * length / (za + length)
    half = 0.5 * s.source_diameter_m + s.spreading_rate * za
    v_rel = centre * math.exp(-_LN2 * (r / half) ** 2) - float(np.dot(v_low, e3))
    size = math.sqrt(v_rel * v_rel + _SPEED_EPS**2)
    dist = math.sqrt(float(np.dot(dp, dp)) + _LENGTH_EPS**2)
    g = _smooth(z / s.axial_blend_m) * _smooth((s.range_m - dist) / s.range_blend_m)
    pressure = 0.5 * c.air_density_kg_m3 * s.drag_coefficient * c.body_area_m2 * v_rel * size
    return g * pressure * e3


def _smooth(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


class DelayedWake(CompiledInteraction):
    """The delayed Gaussian wake on every pair (casadi form; module docstring)."""

    def __init__(
        self,
        vehicles: Sequence[VehicleParams],
        settings: WakeSettings,
        environment: Environment,
        hover_induced_m_s: float,
        gust: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        super().__init__(vehicles, gust)
        self.settings = settings
        self.environment = environment
        self.hover_induced_m_s = hover_induced_m_s

    def pair_sym(self, target: BodySym, other: BodySym) -> tuple[ca.SX, ca.SX]:
        s = self.settings
        c = wake_constants(target.params, self.environment, self.hover_induced_m_s)
        e3 = -other.rot[:, 2]
        hover = other.params.mass_kg * c.gravity_m_s2
        u0 = c.hover_induced_m_s * ca.sqrt(ca.fmin(ca.fmax(other.thrust, 0.0) / hover, 1.0))
        length = s.decay_constant * s.source_diameter_m
        p_src = other.p
        if s.transport_delay:
            z = ca.fmax(ca.dot(target.p - p_src, e3), 0.0)
            delay = (0.5 * z * z + length * z) / ((u0 + _SPEED_EPS) * length)
            p_src = p_src - other.v * ca.fmin(delay, s.max_delay_s)
        dp = target.p - p_src
        z = ca.dot(dp, e3)
        radial = dp - z * e3
        r = ca.sqrt(ca.dot(radial, radial) + _LENGTH_EPS**2)
        za = ca.fmax(z, 0.0)
        centre = u0 * length / (za + length)
        half = 0.5 * s.source_diameter_m + s.spreading_rate * za
        v_rel = centre * ca.exp(-_LN2 * (r / half) ** 2) - ca.dot(target.v, e3)
        size = ca.sqrt(v_rel * v_rel + _SPEED_EPS**2)
        dist = ca.sqrt(ca.dot(dp, dp) + _LENGTH_EPS**2)
        g = smoothstep(z / s.axial_blend_m) * smoothstep((s.range_m - dist) / s.range_blend_m)
        pressure = 0.5 * c.air_density_kg_m3 * s.drag_coefficient * c.body_area_m2 * v_rel * size
        return g * pressure * e3, ca.SX.zeros(3)
