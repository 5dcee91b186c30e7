"""Training settings of the KNODE-DW residual (defaults here; a TOML file may override them)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from groundstation.control.settings import NOMINAL_MOTOR_LAG_S
from models.downwash_table import controller_downwash
from models.knode.constants import TRAINED_SET
from models.params import DownwashParams
from models.schema import bounded, build, read_toml

from .dataset import DEFAULT_COMMAND_LATENCY_S, ActuatorModel


@dataclass(frozen=True)
class LossWeights:
    """Row weights of the one-step loss; errors are divided by dt first (rate units)."""

    position: float = bounded(1.0, ge=0.0)
    velocity: float = bounded(10.0, ge=0.0)
    attitude: float = bounded(0.1, ge=0.0)
    rates: float = bounded(0.001, ge=0.0)


@dataclass(frozen=True)
class TrainSettings:
    """Architecture, optimiser and data settings; times in s.

    ``sample_period_s = 0`` uses each log's own sample period; ``source = ""`` picks the
    state source per vehicle (plant truth, else mocap). ``rate_time_constant_s`` is the
    first-order rate-loop lag of the 13-state model (torque branch only). Samples with the
    learning vehicle below ``min_altitude_m`` (world z) are dropped: ground effect and floor
    contact are not downwash. ``downwash_file``: an identified DW table
    (``tools.identify_downwash``, docs/identify.md) whose constants the residual completes
    instead of the controller set's ("": the controller set); they are recorded in the model
    (``models.knode.constants``), and a controller flying other constants refuses the model.
    ``remove_thrust_bias``: each learning vehicle's thrust-map error, measured per flight
    where no jet reaches it, is added to its thrust before training
    (``tools.knode.dataset.thrust_bias_m_s2``), so the residual does not learn the training
    vehicle's rotors as downwash (docs/identify.md, "In the campaign").
    The applied input is the logged command ``command_latency_s``
    later, its thrust through a first-order motor lag of ``motor_time_constant_s`` (None: the
    ground's nominal lag, groundstation.control.settings; 0: no lag), see
    ``tools.knode.dataset.ActuatorModel``.
    """

    arch: Literal["hardware", "simulation"] = "hardware"
    hidden: tuple[int, ...] = bounded((), ge=1)
    seed: int = bounded(0, ge=0)
    epochs: int = bounded(300, ge=1, le=100000)
    batch_size: int = bounded(512, ge=1)
    learning_rate: float = bounded(1e-2, gt=0.0, le=1.0)
    patience_epochs: int = bounded(40, ge=1)
    min_improvement: float = bounded(1e-4, ge=0.0, doc="relative, on the validation loss")
    val_fraction: float = bounded(0.25, gt=0.0, lt=1.0)
    sample_period_s: float = bounded(0.0, ge=0.0, le=0.5)
    source: str = ""
    rate_time_constant_s: float = bounded(0.03, gt=0.0, le=1.0)
    min_altitude_m: float = bounded(0.25, doc="samples of a vehicle lower than this are dropped")
    motor_time_constant_s: float | None = bounded(None, ge=0.0, le=1.0)
    command_latency_s: float = bounded(DEFAULT_COMMAND_LATENCY_S, ge=0.0, le=0.5)
    downwash_file: str = bounded("", doc="identified DW table the residual completes")
    remove_thrust_bias: bool = False
    loss: LossWeights = field(default_factory=LossWeights)


def actuator_of(settings: TrainSettings) -> ActuatorModel:
    tau = settings.motor_time_constant_s
    if tau is None:
        tau = NOMINAL_MOTOR_LAG_S
    return ActuatorModel(settings.command_latency_s, tau)


def downwash_of(settings: TrainSettings) -> DownwashParams:
    """The DW constants the residual is trained on top of (a bad table: ConfigError)."""
    table = settings.downwash_file
    return controller_downwash(TRAINED_SET, Path(table) if table else None)


def load_settings(path: str | Path) -> TrainSettings:
    return build(TrainSettings, read_toml(path), path)
