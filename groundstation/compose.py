"""Composition from a FlightConfig: controllers, their residuals, the simulated world.

The one place that turns validated config into the objects the simulator and the processes
run, so both build them the same way.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache
from pathlib import Path

from groundstation.control.controller import VehicleController
from groundstation.control.reference import Limits, VehicleReference, team_references
from models import knode
from models import params as model_params
from models.plant.plant import Plant
from models.plant.vehicle import VehicleSpec


class SetupError(ValueError):
    """A flight setup that validated as config but cannot be flown (one clear message)."""


@cache
def _residual(path: str) -> knode.KnodeResidual:
    return knode.load_knode(path)


def residual_for(config, vehicle: str) -> knode.KnodeResidual | None:
    """The KNODE-DW residual a vehicle's controller needs (None for the other variants)."""
    return _residual_of(vehicle, config.controller_for(vehicle))


def _residual_of(vehicle: str, settings) -> knode.KnodeResidual | None:
    if settings.downwash_model != "knode_dw":
        return None
    path = Path(settings.knode_model) if settings.knode_model else knode.default_model_path()
    if not path.with_suffix(".npz").exists():
        raise SetupError(
            f"{vehicle}: variant {settings.variant} needs a KNODE-DW model, and "
            f"{path} does not exist (train one with python -m tools.train_knode, "
            f"or set controllers.{vehicle}.knode_model)"
        )
    try:
        return _residual(str(path))
    except knode.KnodeModelError as exc:
        raise SetupError(f"{vehicle}: {exc}") from None


def command_period_s(config, vehicle: str) -> float:
    return 1.0 / config.radios[config.radio_of(vehicle)].command_rate_hz


def build_controller(config, vehicle: str, compile_code: bool = True) -> VehicleController:
    """The controller of one vehicle as its config says. Controllers keep no flight state
    (it travels in ControllerState), so one built for the same settings is reused."""
    return _controller(
        vehicle,
        config.controller_for(vehicle),
        config.vehicles[vehicle].mass_kg,
        command_period_s(config, vehicle),
        compile_code,
    )


@cache
def _controller(vehicle, settings, mass_kg, period_s, compile_code):
    return VehicleController(
        vehicle,
        settings,
        mass_kg,
        period_s,
        residual=_residual_of(vehicle, settings),
        compile_code=compile_code,
    )


def references(config, limits: Limits | None = None) -> dict[str, VehicleReference]:
    """Per-vehicle references, checked against the limits (SetupError when unreachable)."""
    refs = team_references(config)
    for ref in refs.values():
        try:
            ref.check(limits or Limits())
        except ValueError as exc:
            raise SetupError(str(exc)) from None
    return refs


def plant_vehicles(config) -> list[VehicleSpec]:
    """The simulated vehicles: the config's mass on the stock parameters, on their pads."""
    base = model_params.crazyflie()
    specs = []
    for name in config.vehicle_names:
        vc = config.vehicles[name]
        # the firmware's own thrust map is the truth; a ground-side bench fit
        # (command_map) only changes what the ground sends
        specs.append(
            VehicleSpec(
                name, base.with_mass(vc.mass_kg), vc.thrust, tuple(float(c) for c in vc.pad_m)
            )
        )
    return specs


def build_plant(config, seed: int | None = None, extra_interactions=()) -> Plant:
    """The simulated world of a flight setup; ``seed`` overrides the config's, and
    ``extra_interactions`` (InteractionModel) act on top of the built-in aerodynamics."""
    settings = config.plant if seed is None else replace(config.plant, seed=seed)
    vehicles = plant_vehicles(config)
    if not extra_interactions:
        return Plant(settings, vehicles)
    builtin = Plant(settings, vehicles).default_interactions()
    return Plant(settings, vehicles, [*builtin, *extra_interactions])


def warm_solve_p95(controller, period_s: float, trials: int = 60) -> float:
    """95th-percentile solve time [ms] of ``trials`` warm solves on a vehicle hovering under
    a neighbour, ticked at ``period_s`` (the first quarter, which pages code in, is dropped)."""
    import numpy as np

    n = controller.settings.horizon_steps
    own = np.r_[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    above = np.r_[0.0, 0.0, 1.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    ref = np.tile(np.r_[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (n + 1, 1))
    state, times = controller.initial_state(), []
    for k in range(trials):
        state, out = controller.step(state, own, [above], k * period_s, ref, deadline_ms=np.inf)
        times.append(out.solve_ms)
    return float(np.percentile(times[trials // 4 :], 95))


def check_solver_budget(
    controller, period_s: float, trials: int = 60, fraction: float = 0.8
) -> float:
    """Refuse (SetupError) a controller whose warm solves take more than ``fraction`` of its
    command period here; returns the measured p95 [ms]. Run it where the controller flies."""
    p95 = warm_solve_p95(controller, period_s, trials)
    if p95 > fraction * 1e3 * period_s:
        raise SetupError(
            f"{controller.name}: the {controller.settings.variant} solve takes {p95:.2f} ms "
            f"(p95) here, more than {fraction:.0%} of its {1e3 * period_s:.2f} ms command "
            f"period: lower the rate or the horizon"
        )
    return p95


def flight_meta_of(config, flight_id: str, **extra) -> dict:
    """The flight log's meta.json for a flight of this setup (vehicles, formation,
    controllers, the supervisor's separation and geofence for replays, and ``extra``)."""
    from models.flightlog import flight_meta

    vehicles = {
        v: {
            "mass_kg": config.vehicles[v].mass_kg,
            "radio": config.radio_of(v),
            "rate_hz": config.radios[config.radio_of(v)].command_rate_hz,
        }
        for v in config.vehicle_names
    }
    formation = {
        "name": config.formation.name,
        "slots": {k: list(s) for k, s in config.formation.slots.items()},
    }
    controllers = {v: config.controller_for(v).variant for v in config.vehicle_names}
    sup = config.supervisor
    return flight_meta(
        flight_id,
        vehicles,
        formation,
        controllers,
        config=str(config.source),
        separation_m=[sup.separation.xy_m, sup.separation.z_m],
        geofence_m=[list(sup.geofence.min_m), list(sup.geofence.max_m)],
        **extra,
    )
