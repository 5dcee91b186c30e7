"""Physical parameters of the Crazyflie 2.1 and of the downwash model, loaded from ``params/``.

All values are SI. The files carry the source of every constant in comments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Literal

from models.schema import bounded, build, check_schema_version, read_toml

PARAMS_DIR = Path(__file__).parent / "params"
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body and rotor constants of one quadrotor (SI units, body z up)."""

    mass_kg: float = bounded(gt=0.0, le=10.0)
    body_length_m: float = bounded(gt=0.0, le=2.0)
    arm_length_m: float = bounded(gt=0.0, le=1.0)
    inertia_kg_m2: tuple[float, ...] = bounded(gt=0.0, length=3)
    max_thrust_per_motor_n: float = bounded(gt=0.0)
    rotor_radius_m: float = bounded(gt=0.0)
    yaw_moment_per_thrust_m: float = bounded(gt=0.0)
    motor_time_constant_s: float = bounded(ge=0.0, le=1.0)

    @property
    def max_thrust_n(self) -> float:
        """Collective thrust with every motor saturated [N]."""
        return 4.0 * self.max_thrust_per_motor_n

    def with_mass(self, mass_kg: float) -> VehicleParams:
        from dataclasses import replace

        return replace(self, mass_kg=mass_kg)


@dataclass(frozen=True)
class Environment:
    gravity_m_s2: float = bounded(gt=0.0)
    air_density_kg_m3: float = bounded(gt=0.0)


@dataclass(frozen=True)
class JetParams:
    hover_induced_velocity_m_s: float = bounded(gt=0.0)
    b_d: float = bounded(gt=0.0)
    z0: float = bounded(lt=0.0)


@dataclass(frozen=True)
class QuadratureParams:
    n_radial: int = bounded(ge=1, le=8)
    n_angle: int = bounded(ge=1, le=32)


@dataclass(frozen=True)
class GateParams:
    range_alpha_m: float = bounded(gt=0.0)
    range_blend_m: float = bounded(gt=0.0)
    axial_blend_m: float = bounded(gt=0.0)
    smoothing_m: float = bounded(gt=0.0)


@dataclass(frozen=True)
class DragSet:
    drag_coefficient: float = bounded(ge=0.0)
    spread: float = bounded(gt=0.0)


@dataclass(frozen=True)
class _VehicleFile:
    schema_version: int
    vehicle: VehicleParams
    environment: Environment


@dataclass(frozen=True)
class _DownwashFile:
    schema_version: int
    jet: JetParams
    quadrature: QuadratureParams
    gates: GateParams
    truth: DragSet
    controller: DragSet
    hardware: DragSet


DragSetName = Literal["truth", "controller", "hardware"]


@dataclass(frozen=True)
class DownwashParams:
    """Everything the DW model needs for one constant set (truth, controller or hardware).

    ``length_scale_m`` is lambda (the body length of the *source* vehicle), ``disc_radius_m``
    the radius of the lower vehicle's drag disc, A_b = pi (lambda/2)^2.
    """

    jet: JetParams
    quadrature: QuadratureParams
    gates: GateParams
    drag: DragSet
    air_density_kg_m3: float
    length_scale_m: float

    @property
    def disc_radius_m(self) -> float:
        return 0.5 * self.length_scale_m

    @property
    def disc_area_m2(self) -> float:
        return math.pi * self.disc_radius_m**2


def load_vehicle(
    path: str | Path = PARAMS_DIR / "crazyflie21.toml",
) -> tuple[VehicleParams, Environment]:
    data = read_toml(path)
    check_schema_version(data, path, SCHEMA_VERSION)
    parsed = build(_VehicleFile, data, path)
    return parsed.vehicle, parsed.environment


def load_downwash(
    which: DragSetName = "controller",
    path: str | Path = PARAMS_DIR / "downwash.toml",
    vehicle_path: str | Path = PARAMS_DIR / "crazyflie21.toml",
) -> DownwashParams:
    data = read_toml(path)
    check_schema_version(data, path, SCHEMA_VERSION)
    parsed = build(_DownwashFile, data, path)
    vehicle, env = load_vehicle(vehicle_path)
    return DownwashParams(
        jet=parsed.jet,
        quadrature=parsed.quadrature,
        gates=parsed.gates,
        drag=getattr(parsed, which),
        air_density_kg_m3=env.air_density_kg_m3,
        length_scale_m=vehicle.body_length_m,
    )


@cache
def crazyflie() -> VehicleParams:
    """The default vehicle parameters (cached)."""
    return load_vehicle()[0]


@cache
def environment() -> Environment:
    return load_vehicle()[1]


@cache
def downwash(which: DragSetName = "controller") -> DownwashParams:
    """The default downwash constants for one set (cached)."""
    return load_downwash(which)
