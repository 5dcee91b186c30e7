"""The root of a loaded flight setup, :class:`FlightConfig`, and its per-vehicle look-ups."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from groundstation.config.tables import (
    BusSettings,
    FormationConfig,
    LoggingSettings,
    MocapSettings,
    RadioConfig,
    SupervisorSettings,
    TrajectorySettings,
    Vec,
    VehicleConfig,
    ViewerSettings,
)
from groundstation.control.settings import ControllerSettings
from models.plant.settings import PlantSettings


@dataclass(frozen=True)
class FlightConfig:
    """One validated flight setup file. Treat it as read-only (its dicts are not copied).

    ``controllers`` holds the resolved settings of every vehicle (``[controllers.default]``
    with the vehicle's own table merged over it). Paths are absolute.
    """

    source: Path
    vehicles: dict[str, VehicleConfig]
    radios: dict[str, RadioConfig]
    formation: FormationConfig
    trajectory: TrajectorySettings
    controllers: dict[str, ControllerSettings]
    supervisor: SupervisorSettings
    plant: PlantSettings
    mocap: MocapSettings
    bus: BusSettings
    logging: LoggingSettings
    viewer: ViewerSettings

    @property
    def vehicle_names(self) -> tuple[str, ...]:
        """Vehicle names in file order."""
        return tuple(self.vehicles)

    def _known(self, vehicle: str) -> str:
        if vehicle not in self.vehicles:
            known = ", ".join(self.vehicles)
            raise KeyError(f"unknown vehicle {vehicle!r} (vehicles: {known})")
        return vehicle

    def controller_for(self, vehicle: str) -> ControllerSettings:
        """The resolved controller settings of ``vehicle``, with the formation's separation
        constraints (``formation.mpc_separation``)."""
        settings = self.controllers[self._known(vehicle)]
        return replace(settings, separation=self.formation.mpc_separation)

    def radio_of(self, vehicle: str) -> str:
        """Name of the radio that carries ``vehicle``."""
        self._known(vehicle)
        return next(name for name, radio in self.radios.items() if vehicle in radio.vehicles)

    def vehicles_on(self, radio: str) -> tuple[str, ...]:
        """The vehicles a radio carries, in the order its table lists them."""
        if radio not in self.radios:
            raise KeyError(f"unknown radio {radio!r} (radios: {', '.join(self.radios)})")
        return self.radios[radio].vehicles

    def start_position(self, vehicle: str) -> Vec:
        """The vehicle's slot when the traverse starts: centre_start_m + slot, world [m]."""
        slot = self.formation.slots[self._known(vehicle)]
        return tuple(c + s for c, s in zip(self.formation.centre_start_m, slot, strict=True))

    def traverse_of(self, vehicle: str) -> Vec:
        """The vehicle's traverse displacement: its override or the formation's, world [m]."""
        self._known(vehicle)
        return self.trajectory.traverse_override.get(vehicle, self.trajectory.traverse_m)

    def end_position(self, vehicle: str) -> Vec:
        """Where the vehicle is when the traverse ends, world [m]."""
        start, move = self.start_position(vehicle), self.traverse_of(vehicle)
        return tuple(a + b for a, b in zip(start, move, strict=True))
