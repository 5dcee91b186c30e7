"""Entity paths and time series of the recording: the one place that names them.

Tree (world frame W, z up, metres; <v> is a vehicle name):

- ``world``: floor and geofence boxes.
- ``world/vehicles/<v>``: the vehicle position (a translation). Below it
  ``separation``, the supervisor's ellipsoid (axis-aligned in W), and ``body``, the attitude
  (a rotation B -> W) holding the body ``model``, its ``axes`` and the ``downwash`` cone.
- ``world/references/<v>``: the reference point; ``world/predictions/<v>``: the MPC
  predicted trajectory.
- ``timeseries/<series>/<key>``: one scalar series per vehicle (or process) and quantity.
- ``events``: supervisor, launcher and viewer events as text lines.
"""

from __future__ import annotations

from dataclasses import dataclass

from rerun import escape_entity_path_part

TIMELINE = "flight_time"
"""The timeline every sample is placed on: seconds on the flight clock (a duration)."""

APPLICATION_ID = "tight-formation"

WORLD = "world"
FLOOR = "world/floor"
GEOFENCE = "world/geofence"
EVENTS = "events"
TIMESERIES = "timeseries"


def _part(name: str) -> str:
    return escape_entity_path_part(name)


def vehicle(name: str) -> str:
    """Position of a vehicle (translation in W)."""
    return f"world/vehicles/{_part(name)}"


def body(name: str) -> str:
    """Attitude of a vehicle (rotation B -> W); children are in the body frame."""
    return f"{vehicle(name)}/body"


def body_model(name: str) -> str:
    return f"{body(name)}/model"


def body_axes(name: str) -> str:
    return f"{body(name)}/axes"


def downwash(name: str) -> str:
    """The jet region below the vehicle, in its body frame."""
    return f"{body(name)}/downwash"


def separation(name: str) -> str:
    """The separation ellipsoid: under the position, not the attitude (axis-aligned in W)."""
    return f"{vehicle(name)}/separation"


def reference(name: str) -> str:
    return f"world/references/{_part(name)}"


def prediction(name: str) -> str:
    return f"world/predictions/{_part(name)}"


@dataclass(frozen=True)
class Series:
    """A time-series quantity: one panel, one series per key (vehicle or process)."""

    name: str
    title: str
    components: tuple[str, ...] = ("",)

    def path(self, key: str) -> str:
        return f"{TIMESERIES}/{self.name}/{_part(key)}"

    @property
    def origin(self) -> str:
        return f"{TIMESERIES}/{self.name}"


Z_ERROR = Series("z_error_m", "z error, z - z_ref [m]")
THRUST = Series("thrust_n", "thrust command [N]")
L1 = Series("l1_m_s2", "L1 disturbance estimate, world [m/s^2]", ("x", "y", "z"))
A_MODEL = Series(
    "a_model_m_s2", "modelled interaction acceleration, world [m/s^2]", ("x", "y", "z")
)
SOLVE = Series("solve_ms", "solve time [ms]")
LATENCY = Series("latency_ms", "mocap frame to command [ms]")
LATE_TICKS = Series("late_ticks", "late ticks (cumulative)")
VERDICT = Series("verdict_level", "verdict: 0 ok, 1 warn, 2 land, 3 stop")
LINK_LATENCY = Series("link_latency_ms", "radio link latency [ms]")
LINK_LOST = Series("link_lost", "radio packets lost (cumulative)")

ALL_SERIES: tuple[Series, ...] = (
    Z_ERROR,
    THRUST,
    L1,
    A_MODEL,
    SOLVE,
    LATENCY,
    LATE_TICKS,
    VERDICT,
    LINK_LATENCY,
    LINK_LOST,
)

VERDICT_KEY = "supervisor"
"""Series key of the verdict level (one per flight, not per vehicle)."""

VERDICT_LEVELS = {"ok": 0, "warn": 1, "land": 2, "stop": 3}
