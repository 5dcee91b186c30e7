"""KNODE-DW for a named plant: record its training flights, train, evaluate, cache.

    python -m tools.knode.per_plant --plant hardware_like [--seed 0] [--force] [--json]

The residual is learned from the KNODE-DW paper's training flights (tools/record_training.py:
static top and stacked, 0.3 / 0.35 / 0.4 m, 0.4 m/s, nominal MPC) flown on the plant it will
fly: the profile models/params/plants/<plant>.toml laid over the flights' plant ("truth":
none, today's DW truth), flight seeds offset by 100 x ``--seed``. The model is cached in
models/trained/knode_dw_<plant>_s<seed>.npz (+ .json, with the evaluation on the test
flights); a later call reuses it unless ``--force``. Flights go to runs/knode/<plant>_s<seed>.
A campaign with ``plant_profile = "<plant>"`` flies this model (``knode_seed``, default 0).
``--downwash-file <table>`` trains the residual on an identified table's DW constants instead
of the controller set's (the same flights; the model is knode_dw_<plant>_on_<table>_s<seed>):
the KNODE-DW of a controller that flies that table (a campaign study's ``downwash_file`` with
``downwash_knode_model``; docs/identify.md).
Prints a table; with ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from models.plant.profiles import knode_model_path as model_path
from models.schema import ConfigError

TRUTH = "truth"


def flights_dir(plant: str, seed: int) -> Path:
    return Path("runs") / "knode" / f"{plant}_s{seed}"


def plant_table(plant: str) -> dict:
    from models.plant.profiles import load_profile

    return {} if plant == TRUTH else load_profile(plant)


def run(
    plant: str,
    seed: int = 0,
    force: bool = False,
    epochs: int | None = None,
    downwash_file: str = "",
    remove_thrust_bias: bool = False,
) -> dict:
    """Record (unless recorded), train (unless cached or ``force``), evaluate; a summary.
    ``downwash_file``: the identified DW table the residual completes ("": the controller
    set); ``remove_thrust_bias``: train without the training vehicle's thrust-map error (the
    model's name ends in _nobias_s<seed>)."""
    import dataclasses

    from models.downwash_table import load_table
    from models.knode import load_knode, save_knode
    from tools.knode.evaluate import evaluate
    from tools.knode.prediction import actuator_for
    from tools.knode.settings import TrainSettings
    from tools.knode.trainer import train
    from tools.record_training import FLIGHTS, record

    if downwash_file:  # a bad table fails before minutes of flights
        load_table(downwash_file)
    table = plant_table(plant)
    out, path = flights_dir(plant, seed), model_path(plant, seed, downwash_file, remove_thrust_bias)
    wall = {"record_s": 0.0, "train_s": 0.0, "evaluate_s": 0.0}
    split_dirs = {
        split: [out / split / f"{s}_{sep:.2f}_s{k + 100 * seed}" for s, sep, k in flights]
        for split, flights in FLIGHTS.items()
    }
    missing = [
        s for s, dirs in split_dirs.items() if not all((d / "meta.json").exists() for d in dirs)
    ]
    trained_now = force or not path.exists()
    if missing and (trained_now or "test" in missing):
        t0 = time.perf_counter()
        record(out, overwrite=True, splits=missing, plant=table, seed_offset=100 * seed)
        wall["record_s"] = time.perf_counter() - t0
    if trained_now:
        t0 = time.perf_counter()
        settings = TrainSettings(
            seed=seed, downwash_file=downwash_file, remove_thrust_bias=remove_thrust_bias
        )
        if epochs:
            settings = dataclasses.replace(settings, epochs=epochs)
        model, meta = train(split_dirs["train"], split_dirs["validation"], settings, False)
        command = f"python -m tools.knode.per_plant --plant {plant} --seed {seed}"
        command += f" --downwash-file {downwash_file}" if downwash_file else ""
        command += " --remove-thrust-bias" if remove_thrust_bias else ""
        save_knode(model, path, command=command, plant=plant, plant_table=table)
        wall["train_s"] = time.perf_counter() - t0
    residual = load_knode(path)
    t0 = time.perf_counter()
    results = evaluate(split_dirs["test"], residual, 20, 0.05, None, actuator_for(residual))
    wall["evaluate_s"] = time.perf_counter() - t0
    model = os.path.relpath(path)
    summary = {"plant": plant, "seed": seed, "model": model, "trained_now": trained_now}
    summary["downwash_file"] = downwash_file
    summary["remove_thrust_bias"] = remove_thrust_bias
    summary["wall_s"] = {k: round(v, 1) for k, v in wall.items()}
    summary["test"] = {
        flight: {kind: row[kind]["one_step_vdot_rmse"] for kind in row}
        for flight, row in results.items()
    }
    path.with_suffix(".eval.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    import torch

    from models.plant.profiles import profile_names

    p = argparse.ArgumentParser(description="KNODE-DW for a named plant")
    p.add_argument("--plant", required=True, choices=(TRUTH, *profile_names()))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--force", action="store_true", help="train again even when cached")
    p.add_argument("--epochs", type=int, default=None)
    p.add_argument("--downwash-file", default="", help="identified DW table to train on")
    p.add_argument("--remove-thrust-bias", action="store_true",
                   help="train without the training vehicle's thrust-map error")  # fmt: skip
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    try:
        summary = run(args.plant, args.seed, args.force, args.epochs, args.downwash_file,
                      args.remove_thrust_bias)  # fmt: skip
    except ConfigError as exc:  # a bad --downwash-file
        print(f"config error: {exc}", file=sys.stderr)
        return 2
    state = "trained now" if summary["trained_now"] else "cached"
    print(f"{args.plant} seed {args.seed}: {summary['model']} ({state}); wall {summary['wall_s']}")
    print("test flights, one-step velocity-derivative RMSE [m/s^2]")
    kinds = list(next(iter(summary["test"].values())))
    print(f"{'flight':<24}" + "".join(f"{k:>12}" for k in kinds))
    for flight, row in summary["test"].items():
        print(f"{flight:<24}" + "".join(f"{row[k]:>12.3f}" for k in kinds))
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
