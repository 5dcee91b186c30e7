"""What the 3D view needs to know about a flight: :class:`SceneSpec`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from models import params
from models.params import DownwashParams

Vec = tuple[float, ...]


@dataclass(frozen=True)
class SceneSpec:
    """Static facts of the drawn scene (world frame W, z up, metres).

    ``separation_m`` is the supervisor's ellipsoid (horizontal radius, vertical radius),
    ``geofence_m`` the flight box (min corner, max corner) or None, ``downwash`` the jet
    constants the cone below each vehicle is drawn from, down to ``downwash_depth_m``.
    """

    vehicles: tuple[str, ...]
    separation_m: tuple[float, float] = (0.1, 0.12)
    body_length_m: float = 0.1
    geofence_m: tuple[Vec, Vec] | None = None
    downwash_depth_m: float = 0.6
    downwash: DownwashParams = field(default_factory=lambda: params.downwash("controller"))

    def __post_init__(self) -> None:
        if not self.vehicles:
            raise ValueError("a scene needs at least one vehicle")
        if len(set(self.vehicles)) != len(self.vehicles):
            raise ValueError(f"vehicle names repeat: {self.vehicles}")
        if min(self.separation_m) <= 0.0 or self.body_length_m <= 0.0:
            raise ValueError("separation radii and body length must be positive")

    def index(self, vehicle: str) -> int:
        """Position of a vehicle in the list (its colour); unknown names go after the list."""
        try:
            return self.vehicles.index(vehicle)
        except ValueError:
            return len(self.vehicles) + sum(map(ord, vehicle))

    @classmethod
    def from_config(cls, config: Any) -> SceneSpec:
        """From a :class:`groundstation.config.FlightConfig`."""
        sup = config.supervisor
        return cls(
            vehicles=tuple(config.vehicle_names),
            separation_m=(sup.separation.xy_m, sup.separation.z_m),
            body_length_m=params.crazyflie().body_length_m,
            geofence_m=(tuple(sup.geofence.min_m), tuple(sup.geofence.max_m)),
        )

    @classmethod
    def from_log_meta(cls, meta: Mapping[str, Any], vehicles: tuple[str, ...]) -> SceneSpec:
        """From a flight log's ``meta.json`` (optional keys ``separation_m``, ``geofence_m``)."""
        kwargs: dict[str, Any] = {"vehicles": vehicles}
        if "separation_m" in meta:
            xy, z = meta["separation_m"]
            kwargs["separation_m"] = (float(xy), float(z))
        if "geofence_m" in meta:
            lo, hi = meta["geofence_m"]
            kwargs["geofence_m"] = (tuple(map(float, lo)), tuple(map(float, hi)))
        return cls(**kwargs)
