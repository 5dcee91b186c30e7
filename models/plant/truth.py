"""The built-in truth aerodynamics a plant's settings select (docs/models.md, section 4.3).

One place that turns ``PlantSettings`` and a trial's draw (models.plant.uncertainty) into the
compiled interaction models: the truth downwash of the named family (``downwash.model``), the
below-interaction, ground effect, and the optional rotor families.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from models import params as default_params
from models.params import Environment
from models.plant.interactions import (
    BelowInteraction,
    CompiledInteraction,
    GroundEffect,
    TruthDownwash,
)
from models.plant.rotor_aero import DescentInflow, RotorDrag
from models.plant.settings import PlantSettings
from models.plant.uncertainty import PlantDraw
from models.plant.vehicle import VehicleSpec
from models.plant.wake import DelayedWake


def truth_interactions(
    s: PlantSettings, vehicles: Sequence[VehicleSpec], env: Environment, draw: PlantDraw
) -> list[CompiledInteraction]:
    """The models the settings enable, on the vehicles' true (drawn) constants."""
    params = [v.params for v in vehicles]
    turb = s.turbulence
    models: list[CompiledInteraction] = []
    if s.downwash.enabled:
        nominal = default_params.downwash(s.downwash_set)
        gust = (turb.intensity, turb.lateral_intensity)
        if s.downwash.model == "delayed_wake":
            wake = replace(
                s.wake,
                drag_coefficient=s.wake.drag_coefficient * draw.downwash_drag_scale,
                spreading_rate=s.wake.spreading_rate * draw.downwash_spread_scale,
            )
            hover_induced = nominal.jet.hover_induced_velocity_m_s
            models.append(DelayedWake(params, wake, env, hover_induced, gust))
        else:
            downwash = replace(nominal, drag=draw.downwash(nominal.drag))
            scaled = s.downwash.scale_with_thrust
            models.append(TruthDownwash(params, downwash, env, scaled, gust))
    if s.below.enabled:
        gust = (s.below.turbulence_intensity, s.below.lateral_turbulence_intensity)
        models.append(BelowInteraction(params, s.below, env, gust))
    if s.ground_effect.enabled:
        models.append(GroundEffect(params, s.ground_effect, s.floor.height_m))
    if s.descent_inflow.enabled:
        models.append(DescentInflow(params, s.descent_inflow, env))
    if s.rotor_drag.enabled:
        models.append(RotorDrag(params, s.rotor_drag, env.gravity_m_s2))
    return models
