"""Typed controller settings (one ``[controllers.<vehicle>]`` table of the config)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from models.downwash_table import controller_downwash
from models.params import DownwashParams
from models.schema import bounded

Variant = Literal["mpc", "dw_mpc", "knode_dw_mpc", "l1_mpc", "l1_dw_mpc", "l1_knode_dw_mpc"]
VARIANTS: tuple[str, ...] = Variant.__args__

NOMINAL_MOTOR_LAG_S = 0.05
"""The ground's nominal motor time constant [s] (L1 predictor, KNODE-DW training): its own
choice within the 0.03-0.14 s that published Crazyflie identifications report
(docs/models.md, "Uncertainty"), never read from the plant, whose true value is drawn per
trial (models.plant.uncertainty)."""
NOMINAL_COMMAND_DELAY_S = 0.01
"""The ground's nominal delay from a logged command to the motors [s]: radio + firmware."""


@dataclass(frozen=True)
class L1Settings:
    """The L1 adaptive module (paper eqs. 4-6) on the velocity predictor.

    ``a_diag`` is the diagonal of the Hurwitz matrix A [1/s] (negative), ``cutoff_rad_s`` the
    low-pass cut-off alpha [rad/s] (4: at 8 the estimate's noise, std 0.15 m/s^2 in z at
    hover on the mock plant, doubled z_max against MPC without L1; docs/controllers.md); the
    adaptation period T is the time between velocity
    measurements, and a gap longer than ``max_period_s`` restarts the predictor; a measurement
    less than ``min_period_s`` after the previous one is skipped (the gain grows as 1/T, and
    frames that reach the ground in a burst, 0.2-0.6 ms apart from a starved mocap process,
    drove the estimate to its cap in the dry-run; default: half of a 120 Hz frame period);
    ``thrust_lag_s`` is the time constant of the thrust response the predictor assumes (0: the
    command itself, as eq. 4; default: the ground's nominal motor lag
    :data:`NOMINAL_MOTOR_LAG_S` plus :data:`NOMINAL_COMMAND_DELAY_S`; the plant's true lag is
    not known to the ground), applied to the command within the thrust bounds.

    Anti-windup (``anti_windup = "freeze"``): the estimate is held while the previous command
    had an input at its bound or the vehicle is on the floor (ControllerSettings.floor_z_m).
    The estimate is projected onto the accelerations the thrust bounds can hold in hover, and
    ``max_accel_m_s2`` caps each component on top (groundstation/control/l1.py and
    docs/controllers.md say why). "none" is the plain law.
    """

    a_diag: tuple[float, ...] = bounded((-5.0, -5.0, -5.0), lt=0.0, length=3)
    cutoff_rad_s: float = bounded(4.0, gt=0.0, le=500.0)
    max_period_s: float = bounded(0.1, gt=0.0, le=1.0)
    min_period_s: float = bounded(0.004, ge=0.0, le=0.1)
    thrust_lag_s: float = bounded(NOMINAL_MOTOR_LAG_S + NOMINAL_COMMAND_DELAY_S, ge=0.0, le=1.0)
    max_accel_m_s2: float = bounded(12.0, gt=0.0)
    anti_windup: Literal["freeze", "none"] = "freeze"


@dataclass(frozen=True)
class MpcWeights:
    """Diagonal cost weights of the OCP (paper eq. 3); terminal P = terminal_scale * Q."""

    position: tuple[float, ...] = bounded((200.0, 200.0, 500.0), ge=0.0, length=3)
    velocity: tuple[float, ...] = bounded((10.0, 10.0, 20.0), ge=0.0, length=3)
    attitude: tuple[float, ...] = bounded((5.0, 5.0, 5.0, 0.0), ge=0.0, length=4)
    thrust: float = bounded(2.0, ge=0.0)
    rates: tuple[float, ...] = bounded((0.5, 0.5, 0.5), ge=0.0, length=3)
    terminal_scale: float = bounded(5.0, ge=0.0)


@dataclass(frozen=True)
class SeparationSettings:
    """Separation constraints in the OCP (groundstation/control/separation.py): every
    predicted position p_k (k = 1..N) stays outside the ellipsoid of radii (xy_m, xy_m, z_m)
    [m, world axes] around each neighbour's predicted position, linearised to a half-space
    per stage and neighbour and softened by a slack s >= 0 with the exact (L1) penalty
    ``penalty_l1`` s plus ``penalty_l2`` s^2 (cost units per ellipsoid radius of violation),
    so the QP stays feasible. Radii 0 (the default): off. Set per formation, in the flight
    setup's ``[formation.mpc_separation]``. ``neighbours``: how many of the closest
    neighbours the constraints keep away from (at most ``max_neighbours``: the model may
    carry more, for their downwash)."""

    xy_m: float = bounded(0.0, ge=0.0, le=5.0)
    z_m: float = bounded(0.0, ge=0.0, le=5.0)
    penalty_l1: float = bounded(2000.0, gt=0.0)
    penalty_l2: float = bounded(2000.0, gt=0.0)
    neighbours: int = bounded(2, ge=1, le=8)

    @property
    def on(self) -> bool:
        return self.xy_m > 0.0 and self.z_m > 0.0


@dataclass(frozen=True)
class ControllerSettings:
    """One vehicle's controller: variant, OCP size, bounds, weights, solver mode, L1.

    ``predict_delay`` carries each measured state forward by its age (measurement to control
    tick) plus ``actuation_delay_s`` (the radio's command latency) under the last command
    before solving, so the plan starts where the vehicle will be when the command acts;
    not while the vehicle is on the floor (below ``floor_z_m + floor_margin_m``, world z),
    which holds it where it is until the thrust lifts it.

    ``qp_resolves`` bounds the clamped re-solves of one QP when the previous plan's active
    input bounds do not certify (groundstation/control/kkt.py). Then ``rti`` takes the last
    solve (inputs within bounds; the next tick goes on from its corrected active set: with
    the default 0 every tick costs one KKT solve, bounds binding or not), at most
    ``qp_inexact_ticks`` ticks in a row (then, and in ``converge``, hpipm solves the bounded
    QP exactly: it breaks active-set cycles the clamp updates can fall into).

    ``downwash_set`` names the DW constants of models/params/downwash.toml the model uses;
    ``downwash_file`` (a path relative to the config file) points to an identified table
    (models.downwash_table, written by tools.identify_downwash) whose C_D, S (and B d, z0,
    when it has them) replace the set's. :meth:`downwash_params` is what the OCP, the hover
    check and KNODE-DW's DW term use.

    ``separation`` is the formation's (FlightConfig.controller_for sets it from
    ``[formation.mpc_separation]``).
    """

    variant: Variant = "l1_knode_dw_mpc"
    horizon_steps: int = bounded(20, ge=2, le=200)
    step_s: float = bounded(0.05, gt=0.0, le=0.5)
    mode: Literal["rti", "converge"] = "rti"
    max_iterations: int = bounded(20, ge=1, le=500)
    tolerance: float = bounded(1e-6, gt=0.0)
    qp_resolves: int = bounded(0, ge=0, le=50)
    qp_inexact_ticks: int = bounded(64, ge=0, le=10000)
    thrust_min_n: float = bounded(0.0, ge=0.0)
    thrust_max_n: float = bounded(0.62, gt=0.0)
    rate_max_rad_s: tuple[float, ...] = bounded((6.0, 6.0, 3.0), gt=0.0, length=3)
    max_neighbours: int = bounded(2, ge=0, le=8)
    downwash_set: Literal["controller", "hardware", "truth"] = "controller"
    downwash_file: Path | None = None
    knode_model: str = ""
    predict_delay: bool = True
    actuation_delay_s: float = bounded(0.004, ge=0.0, le=0.2)
    floor_z_m: float = 0.0
    floor_margin_m: float = bounded(0.03, ge=0.0, le=1.0)
    weights: MpcWeights = field(default_factory=MpcWeights)
    l1: L1Settings = field(default_factory=L1Settings)
    separation: SeparationSettings = field(default_factory=SeparationSettings)

    def downwash_params(self) -> DownwashParams:
        """The DW constants of this controller (the set, or the identified table)."""
        return controller_downwash(self.downwash_set, self.downwash_file)

    @property
    def uses_l1(self) -> bool:
        return self.variant.startswith("l1_")

    @property
    def downwash_model(self) -> Literal["none", "dw", "knode_dw"]:
        if "knode_dw" in self.variant:
            return "knode_dw"
        if "dw" in self.variant:
            return "dw"
        return "none"
