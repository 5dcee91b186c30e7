"""Train the KNODE-DW residual from flight logs and write the npz + json model files.

    python -m tools.train_knode --logs logs/training/* --out models/trained/knode_dw_hw.npz \
        --arch hardware --seed 0 --epochs 300

``--val-logs`` names the validation flights; without it a seeded fraction of ``--logs`` is
held out (split by flight). ``--config`` reads a TOML file of tools.knode.settings.TrainSettings;
command-line options override it. The last line printed is a JSON summary of the metrics.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from models.knode import default_model_path, save_knode
from tools.knode.settings import TrainSettings, load_settings


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--logs", nargs="+", required=True, type=Path, help="flight directories")
    p.add_argument("--val-logs", nargs="*", type=Path, default=None)
    p.add_argument("--out", type=Path, default=default_model_path())
    p.add_argument("--config", type=Path, default=None, help="TOML of TrainSettings")
    p.add_argument("--arch", choices=("hardware", "simulation"), default=None)
    p.add_argument("--hidden", type=int, nargs="+", default=None, help="hidden layer sizes")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--epochs", type=int, default=None)
    p.add_argument("--batch-size", type=int, default=None)
    p.add_argument("--lr", type=float, default=None, dest="learning_rate")
    p.add_argument("--patience", type=int, default=None, dest="patience_epochs")
    p.add_argument("--dt", type=float, default=None, dest="sample_period_s",
                   help="resampling period [s] (default: each log's own)")  # fmt: skip
    p.add_argument("--source", default=None, help="state source: plant, mocap, ...")
    p.add_argument("--motor-tau", type=float, default=None, dest="motor_time_constant_s",
                   help="motor lag of the applied thrust [s] (0: none)")  # fmt: skip
    p.add_argument("--latency", type=float, default=None, dest="command_latency_s",
                   help="logged command to motors [s]")  # fmt: skip
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def settings_from(args: argparse.Namespace) -> TrainSettings:
    base = load_settings(args.config) if args.config else TrainSettings()
    names = {f.name for f in dataclasses.fields(TrainSettings)}
    overrides = {
        k: v for k, v in vars(args).items() if k in names and v is not None and k != "hidden"
    }
    if args.hidden:
        overrides["hidden"] = tuple(args.hidden)
    return dataclasses.replace(base, **overrides)


def main(argv: list[str] | None = None) -> int:
    import torch

    from tools.knode.trainer import train

    args = parse_args(argv)
    settings = settings_from(args)
    torch.set_num_threads(1)
    model, meta = train(args.logs, args.val_logs, settings, progress=not args.no_progress)
    command = "python -m tools.train_knode " + " ".join(sys.argv[1:] if argv is None else argv)
    npz, js = save_knode(model, args.out, command=command)
    one = meta["metrics"]["one_step"]["validation"]
    print(f"wrote {npz} and {js}")
    print(f"{'validation one-step':<24}{'loss':>12}{'|vdot err| RMSE m/s^2':>24}")
    for kind in ("nominal", "dw", "knode_dw"):
        print(f"{kind:<24}{one[kind]['loss']:>12.5g}{one[kind]['vdot_rmse_m_s2']:>24.4f}")
    summary = {
        "out": str(npz),
        "epochs_run": meta["metrics"]["epochs_run"],
        "best_epoch": meta["metrics"]["best_epoch"],
        **{f"val_vdot_rmse_{k}": one[k]["vdot_rmse_m_s2"] for k in one},
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
