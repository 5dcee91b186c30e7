"""KNODE-DW model files: ``<name>.npz`` (plain arrays) beside ``<name>.json`` (metadata).

Loading reads the JSON with ``json`` and the arrays with ``numpy.load(allow_pickle=False)``;
nothing in either file is executed, and every name, shape and value is checked.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from models.knode.residual import (
    BRANCH_OUTPUTS,
    INPUT_NAMES,
    MODEL_FORMAT,
    MODEL_VERSION,
    BranchSpec,
    KnodeArchitecture,
    KnodeModelError,
    KnodeResidual,
    from_arrays,
)

TRAINED_DIR = Path(__file__).resolve().parent.parent / "trained"


def _paths(path: str | Path) -> tuple[Path, Path]:
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".npz", ".json") else path
    return stem.with_suffix(".npz"), stem.with_suffix(".json")


def save_knode(model: KnodeResidual, path: str | Path, **metadata: Any) -> tuple[Path, Path]:
    """Write ``<path>.npz`` (weights) and ``<path>.json`` (metadata); returns both paths.

    ``metadata`` (e.g. training=, metrics=, data=, seed=) is stored as given, with the format,
    model version, architecture and input normalisation added.
    """
    npz, meta_path = _paths(path)
    npz.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        **model.metadata,
        **metadata,
        "format": MODEL_FORMAT,
        "model_version": MODEL_VERSION,
        "architecture": model.arch.to_json(),
        "input_normalisation": {
            "names": list(INPUT_NAMES),
            "mean": model.input_mean.tolist(),
            "std": model.input_std.tolist(),
        },
        "weights_file": npz.name,
    }
    np.savez(npz, **model.arrays())
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True, allow_nan=False) + "\n")
    return npz, meta_path


def _arch_from_json(data: Any, file: Path) -> KnodeArchitecture:
    try:
        if data["activation"] != "tanh" or list(data["inputs"]) != list(INPUT_NAMES):
            raise KnodeModelError(file, "architecture needs tanh activation and inputs z, r, v")
        branches = []
        for b in data["branches"]:
            if b["name"] not in BRANCH_OUTPUTS:
                raise KnodeModelError(file, f"unknown branch {b['name']!r}")
            if list(b["outputs"]) != list(BRANCH_OUTPUTS[b["name"]]):
                raise KnodeModelError(file, f"branch {b['name']!r}: outputs {b['outputs']}")
            hidden = tuple(int(h) for h in b["hidden"])
            if not hidden or min(hidden) < 1:
                raise KnodeModelError(file, f"branch {b['name']!r}: hidden sizes {hidden}")
            branches.append(BranchSpec(b["name"], hidden))
        if not branches or branches[0].name != "force":
            raise KnodeModelError(file, "the first branch must be the force branch")
        return KnodeArchitecture(str(data["name"]), tuple(branches))
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, KnodeModelError):
            raise
        raise KnodeModelError(file, f"architecture is malformed ({exc!r})") from None


def load_knode(path: str | Path) -> KnodeResidual:
    """Load ``<path>.npz`` + ``<path>.json``; any problem is a :class:`KnodeModelError`."""
    npz, meta_path = _paths(path)
    for p in (npz, meta_path):
        if not p.is_file():
            raise KnodeModelError(p, "file not found")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise KnodeModelError(meta_path, f"not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise KnodeModelError(meta_path, f"not a {MODEL_FORMAT} metadata file")
    if meta.get("model_version") != MODEL_VERSION:
        raise KnodeModelError(
            meta_path,
            f"model_version is {meta.get('model_version')!r}; this code reads {MODEL_VERSION}",
        )
    arch = _arch_from_json(meta.get("architecture"), meta_path)
    norm = meta.get("input_normalisation") or {}
    try:
        with np.load(npz, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise KnodeModelError(npz, f"not a readable npz of plain arrays ({exc})") from None
    try:
        mean, std = np.asarray(norm["mean"], dtype=float), np.asarray(norm["std"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise KnodeModelError(meta_path, "input_normalisation mean/std missing") from None
    return from_arrays(arch, arrays, mean, std, meta, npz)


def default_model_path() -> Path:
    """The shipped KNODE-DW model (hardware architecture) under models/trained/."""
    return TRAINED_DIR / "knode_dw_hw.npz"
