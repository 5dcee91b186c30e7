"""Commands that need more than the simulator: each registers itself with the CLI.

``dry-run`` flies the main job through the process graph (groundstation/launch.py) on mock
hardware; ``fly`` flies whatever hardware the config names.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import groundstation.campaign.cli  # noqa: F401  (registers the campaign command)
from groundstation.cli import DEFAULT_CONFIG, command


def _flight_arguments(p: argparse.ArgumentParser) -> None:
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


@command("dry-run", "fly the tight formation through the process graph on mock hardware")
def dry_run(args: argparse.Namespace) -> int:
    return _fly(args, mock_only=True)


@command("fly", "fly a setup through the process graph (the hardware its config names)")
def fly(args: argparse.Namespace) -> int:
    return _fly(args, mock_only=False)


dry_run.add_arguments = _flight_arguments
fly.add_arguments = _flight_arguments
