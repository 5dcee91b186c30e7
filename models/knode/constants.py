"""The DW constants a KNODE-DW residual was trained on, and whether a controller flies them.

KNODE-DW is the DW model plus a residual learned on top of it (KNODE-DW paper, section III):
the residual is what the DW model with *its* constants left unexplained in the training
flights, so it only completes the DW term it was trained with. The trainer records those
constants in the model's metadata (``training.dw_constants``): the named set and the four
numbers an identified table can change (C_D, S, B d, z0) and the table's path, if any.
Models written before the record existed say ``"controller"``: the controller set.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from models import params
from models.knode.residual import KnodeResidual
from models.params import DownwashParams

TRAINED_SET = "controller"
"""The named set (models/params/downwash.toml) every residual's DW constants start from."""
_NUMBERS = ("drag_coefficient", "spread", "b_d", "z0")


def constants_record(dw: DownwashParams, table: str = "") -> dict[str, Any]:
    """The metadata record of the DW constants ``dw`` a residual is trained on (``table``:
    the identified table they came from, "" for the controller set itself)."""
    return {
        "set": TRAINED_SET,
        "table": table,
        "drag_coefficient": dw.drag.drag_coefficient,
        "spread": dw.drag.spread,
        "b_d": dw.jet.b_d,
        "z0": dw.jet.z0,
    }


def _numbers(dw: DownwashParams) -> tuple[float, ...]:
    return (dw.drag.drag_coefficient, dw.drag.spread, dw.jet.b_d, dw.jet.z0)


def _record(residual: KnodeResidual | None) -> Any:
    return ((residual.metadata if residual else {}).get("training") or {}).get("dw_constants")


def trained_downwash(residual: KnodeResidual | None) -> DownwashParams:
    """The DW constants ``residual`` was trained on (None or an older model: the controller
    set). A malformed record is a ValueError."""
    base = params.downwash(TRAINED_SET)
    record = _record(residual)
    if record in (None, TRAINED_SET):
        return base
    if not isinstance(record, dict) or record.get("set") != TRAINED_SET:
        raise ValueError(f"training.dw_constants: not a constants record: {record!r}")
    try:
        c_d, spread, b_d, z0 = (float(record[k]) for k in _NUMBERS)
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"training.dw_constants: needs {', '.join(_NUMBERS)}") from None
    drag = replace(base.drag, drag_coefficient=c_d, spread=spread)
    return replace(base, drag=drag, jet=replace(base.jet, b_d=b_d, z0=z0))


def trained_on(residual: KnodeResidual | None) -> str:
    """Where the residual's DW constants came from, for messages: a table's path or the set."""
    record = _record(residual)
    table = record.get("table") if isinstance(record, dict) else ""
    return f"the table {table}" if table else f"the {TRAINED_SET} set"


def mismatch(residual: KnodeResidual, flies: DownwashParams, flies_name: str) -> str:
    """ "" when ``residual`` was trained on the constants ``flies`` (named ``flies_name`` in
    messages, e.g. "the table dw.toml"), else why the pair is refused. A malformed record
    is a ValueError."""
    trained = trained_downwash(residual)
    if same_constants(trained, flies):
        return ""
    return (
        f"trained on the DW constants of {trained_on(residual)} ({describe(trained)}), "
        f"not on {flies_name} ({describe(flies)})"
    )


def same_constants(a: DownwashParams, b: DownwashParams, rel: float = 1e-9) -> bool:
    """True when ``a`` and ``b`` have the same C_D, S, B d and z0 (to ``rel``)."""
    pairs = zip(_numbers(a), _numbers(b), strict=True)
    return all(math.isclose(x, y, rel_tol=rel) for x, y in pairs)


def describe(dw: DownwashParams) -> str:
    """``C_D 1.18, S 0.0997, B d 10.1, z0 -5.82`` (3 significant digits)."""
    c_d, s, b_d, z0 = _numbers(dw)
    return f"C_D {c_d:.3g}, S {s:.3g}, B d {b_d:.3g}, z0 {z0:.3g}"
