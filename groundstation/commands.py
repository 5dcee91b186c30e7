"""The flight commands of the CLI: ``sim`` (the in-process simulator), ``dry-run`` (the main
job through the process graph, groundstation/launch.py, on mock hardware) and ``fly``
(whatever hardware the config names). groundstation.cli lists them in its command table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from groundstation.config import load_config

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "config" / "tight_istack.toml"


def sim_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", type=Path, default=DEFAULT_CONFIG)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-dir", type=Path, default=None, help="write the flight log here")
    p.add_argument(
        "--interpreted", action="store_true", help="do not compile the controllers' generated code"
    )


def run_sim(args: argparse.Namespace) -> int:
    from groundstation.flight_report import format_sim_summary
    from groundstation.sim import simulate

    config = load_config(args.config)
    print(
        f"simulating {config.formation.name} from {args.config} (seed {args.seed}); the "
        "first run of a controller compiles its C code, later runs reuse it",
        flush=True,
    )
    result = simulate(
        config, seed=args.seed, log_dir=args.log_dir, compile_code=not args.interpreted
    )
    print(format_sim_summary(result))
    return 0


def flight_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", type=Path, default=DEFAULT_CONFIG)
    p.add_argument(
        "--run-root", type=Path, default=None,
        help="put the run folder here (default: the config's logging.directory)",
    )  # fmt: skip
    p.add_argument("--viewer", choices=("save", "spawn", "off"), default=None,
                   help="override the config's viewer mode")  # fmt: skip
    p.add_argument(
        "--realtime", action="store_true",
        help="ask for real-time scheduling (SCHED_FIFO by role); off by default: on a 2-core "
        "machine it starved the controllers (docs/runtime.md)",
    )  # fmt: skip


def _fly(args: argparse.Namespace, mock_only: bool) -> int:
    from groundstation.launch import run_cli

    return run_cli(args.config, args.viewer, args.run_root, args.realtime, mock_only)


def dry_run(args: argparse.Namespace) -> int:
    return _fly(args, mock_only=True)


def fly(args: argparse.Namespace) -> int:
    return _fly(args, mock_only=False)
