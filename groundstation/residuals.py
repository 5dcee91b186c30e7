"""The KNODE-DW residual each vehicle's controller flies with, loaded from its model file once
per process (a missing or broken file is a SetupError naming the vehicle). A residual only
completes the DW term it was trained on (``models.knode.constants``): a controller whose DW
constants (``downwash_set``, ``downwash_file``) differ from the residual's is refused too."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from groundstation.errors import SetupError
from models import knode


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
    file = settings.downwash_file
    flies = f"the table {file}" if file else f"the {settings.downwash_set} set"
    try:
        residual = _residual(str(path))
        why = knode.mismatch(residual, settings.downwash_params(), flies)
    except knode.KnodeModelError as exc:
        raise SetupError(f"{vehicle}: {exc}") from None
    except ValueError as exc:  # a malformed constants record
        raise SetupError(f"{vehicle}: {path.with_suffix('.json')}: {exc}") from None
    if why:
        raise SetupError(
            f"{vehicle}: the KNODE-DW residual {path} was {why}, which the controller flies: "
            f"retrain it on those (python -m tools.knode.per_plant --downwash-file ...) "
            f"or fly dw_mpc"
        )
    return residual
