"""Commands that need more than the simulator: each registers itself with the CLI.

``dry-run`` flies the main job. Until the process graph (groundstation/launch.py) is wired in,
it runs the most complete end-to-end flight the project has, the in-process closed loop of the
same controllers and plant, and says so.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from groundstation.cli import DEFAULT_CONFIG, command


def _dry_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", type=Path, default=DEFAULT_CONFIG)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", type=Path, default=Path("runs") / "dry-run")


@command("dry-run", "fly the tight formation on mock hardware and print a summary")
def dry_run(args: argparse.Namespace) -> int:
    from groundstation.config import load_config
    from groundstation.sim import simulate
    from groundstation.summary import format_sim_summary

    config = load_config(args.config)
    print(
        "dry-run: the process graph is not wired in yet; flying the same controllers and "
        "mock plant in the in-process closed loop instead",
        flush=True,
    )
    print("(the first run compiles each controller's C code, later runs reuse it)", flush=True)
    log_dir = args.run_dir / "log"
    result = simulate(config, seed=args.seed, log_dir=log_dir)
    print(format_sim_summary(result))
    print(f"flight log: {log_dir}")
    return 0


dry_run.add_arguments = _dry_run_arguments
