"""Per-trial draws of the plant's physical constants: what the controllers do not know.

With ``[plant.uncertainty] enabled = true`` every trial's plant draws, from its seed, its own
values of the constants a ground station can only estimate; the controllers keep their own
nominal values (the config's ``mass_kg``, the controller settings' ``thrust_lag_s``, the
ground's thrust calibration, the controller's downwash set) and never see the draw.

Per vehicle (uniform unless said):

- ``mass_kg``: the config's mass times U(1 - mass_rel, 1 + mass_rel). Paper section 3 gives
  "approximately 34 g"; a 250 mAh pack alone varies by about a gram (Bitcraze datasheet).
- ``motor_time_constant_s``: the vehicle file's value times k^U(-1, 1) (log-uniform within a
  factor ``motor_time_constant_factor``); published Crazyflie identifications disagree
  between 0.03 and 0.14 s (models/params/crazyflie21.toml names the sources).
- ``thrust_gain``: the true THRUST_MAX over the build's (platform_defaults_cf2.h), times a
  per-motor spread: the firmware maps counts to newtons with the build's constant, the real
  rotors give U(1 - thrust_constant_rel, 1 + thrust_constant_rel) of it (propeller wear,
  motor batch; releases before 2024 used 0.1625 instead of 0.18 N, -10 %), each motor a
  further U(1 - motor_spread_rel, 1 + motor_spread_rel).
- ``body_drag``: the settings' linear drag times U(1 - body_drag_rel, 1 + body_drag_rel).

Per trial: the truth downwash's drag coefficient and jet spread times
U(1 - downwash_rel, 1 + downwash_rel) each (the KNODE-DW paper's own sets differ by 10 % in
C_D and 43 % in spread between its simulator and its controller).

The draw uses a random stream of its own (the trial seed with a fixed tag), so it does not
change the turbulence, sensor noise or radio jitter of the same seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from models.params import DragSet, VehicleParams
from models.schema import bounded

_STREAM_TAG = 0x0C12  # separates the draw's stream from the plant's other uses of the seed


@dataclass(frozen=True)
class UncertaintySettings:
    """Half-widths of the draws (module docstring); ``enabled = false`` is the nominal plant."""

    enabled: bool = False
    mass_rel: float = bounded(0.05, ge=0.0, lt=0.5)
    motor_time_constant_factor: float = bounded(1.6, ge=1.0, le=4.0)
    thrust_constant_rel: float = bounded(0.08, ge=0.0, lt=0.5)
    motor_spread_rel: float = bounded(0.03, ge=0.0, lt=0.5)
    body_drag_rel: float = bounded(0.5, ge=0.0, le=1.0)
    downwash_rel: float = bounded(0.2, ge=0.0, lt=1.0)


@dataclass(frozen=True)
class VehicleDraw:
    """One vehicle's true constants: mass [kg], motor lag [s], per-motor thrust gain (true
    thrust over the firmware's map, M1..M4), linear body drag [N per m/s, body x y z]."""

    mass_kg: float
    motor_time_constant_s: float
    thrust_gain: tuple[float, float, float, float]
    body_drag: tuple[float, float, float]

    def apply(self, params: VehicleParams) -> VehicleParams:
        """``params`` with this draw's mass and motor lag."""
        return replace(
            params, mass_kg=self.mass_kg, motor_time_constant_s=self.motor_time_constant_s
        )


@dataclass(frozen=True)
class PlantDraw:
    """A trial's draw: one VehicleDraw per vehicle (plant order), downwash scales."""

    vehicles: tuple[VehicleDraw, ...]
    downwash_drag_scale: float = 1.0
    downwash_spread_scale: float = 1.0

    def downwash(self, drag: DragSet) -> DragSet:
        """The truth downwash constants of this trial."""
        return DragSet(
            drag.drag_coefficient * self.downwash_drag_scale,
            drag.spread * self.downwash_spread_scale,
        )


def nominal_draw(
    params: Sequence[VehicleParams], body_drag: Sequence[float], tau_s: float | None = None
) -> PlantDraw:
    """No uncertainty: the given constants, unit thrust gains."""
    return PlantDraw(
        tuple(
            VehicleDraw(
                p.mass_kg,
                p.motor_time_constant_s if tau_s is None else tau_s,
                (1.0, 1.0, 1.0, 1.0),
                tuple(float(c) for c in body_drag),
            )
            for p in params
        )
    )


def draw(
    settings: UncertaintySettings,
    seed: int,
    params: Sequence[VehicleParams],
    body_drag: Sequence[float],
    tau_s: float | None = None,
) -> PlantDraw:
    """The plant's constants for a trial of ``seed`` (nominal when not enabled).

    ``params`` are the vehicles' nominal constants, ``body_drag`` the nominal linear drag,
    ``tau_s`` a motor lag that replaces the vehicles' own (PlantSettings.motors)."""
    nominal = nominal_draw(params, body_drag, tau_s)
    if not settings.enabled:
        return nominal
    s = settings
    rng = np.random.default_rng([int(seed), _STREAM_TAG])

    def around(rel: float, size: int | None = None):
        return 1.0 + rel * rng.uniform(-1.0, 1.0, size)

    vehicles = []
    for v in nominal.vehicles:
        mass = v.mass_kg * float(around(s.mass_rel))
        tau = v.motor_time_constant_s * s.motor_time_constant_factor ** rng.uniform(-1.0, 1.0)
        gain = float(around(s.thrust_constant_rel)) * around(s.motor_spread_rel, 4)
        drag = np.asarray(v.body_drag) * float(around(s.body_drag_rel))
        vehicles.append(
            VehicleDraw(
                mass,
                float(tau),
                tuple(float(g) for g in gain),
                tuple(float(c) for c in drag),
            )
        )
    return PlantDraw(tuple(vehicles), float(around(s.downwash_rel)), float(around(s.downwash_rel)))
