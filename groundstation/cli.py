"""Command line: ``python -m groundstation <command>`` (or the ``groundstation`` script).

Every command turns a bad config or an unflyable setup into one clear line on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from groundstation.compose import SetupError
from groundstation.config import ConfigError, format_error, load_config

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "config" / "tight_istack.toml"
COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None]]] = {}


def command(name: str, help_text: str):
    """Register ``fn(args) -> int`` as a subcommand; ``fn.add_arguments(parser)`` optional."""

    def register(fn):
        COMMANDS[name] = (help_text, fn)
        return fn

    return register


def _sim_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", type=Path, default=DEFAULT_CONFIG)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-dir", type=Path, default=None, help="write the flight log here")
    p.add_argument(
        "--interpreted", action="store_true", help="do not compile the controllers' generated code"
    )


@command("sim", "fly a setup in the in-process simulator (no bus) and print its metrics")
def run_sim(args: argparse.Namespace) -> int:
    from groundstation.sim import simulate
    from groundstation.summary import format_sim_summary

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


run_sim.add_arguments = _sim_arguments


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    parser = argparse.ArgumentParser(prog="groundstation", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    _load_runtime_commands()
    for name, (help_text, fn) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        getattr(fn, "add_arguments", lambda _p: None)(p)
        p.set_defaults(run=fn)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    try:
        status = args.run(args)
    except ConfigError as exc:
        print(format_error(exc), file=sys.stderr)
        return 2
    except SetupError as exc:
        print(f"setup error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    logging.getLogger(__name__).info("%s took %.1f s", args.command, time.perf_counter() - started)
    return status


def _load_runtime_commands() -> None:
    """Commands defined next to the code they run register themselves on import."""
    import groundstation.commands  # noqa: F401


if __name__ == "__main__":
    raise SystemExit(main())
