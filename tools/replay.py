"""Turn a flight log (sim or hardware) into a rerun recording with the live view's layout.

    python -m tools.replay <flight-log-dir> [--out file.rrd] [--config setup.toml]
        [--source mocap|plant|replay] [--recording-id ID] [--json]

``--config`` takes the separation ellipsoid and geofence from a flight setup file (default:
the log's meta.json, else defaults); the vehicles are always the log's. Open the result
with ``rerun <file.rrd>``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from groundstation.config import ConfigError, format_error, load_config
from groundstation.viz.readback import read_recording
from groundstation.viz.replay import replay_to_rrd
from models.flightlog import FlightLogError


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log_dir", type=Path, help="flight-log directory")
    p.add_argument("--out", type=Path, default=None, help="output .rrd (default: in the log)")
    p.add_argument("--config", type=Path, default=None, help="flight setup TOML for the scene")
    p.add_argument("--source", default=None, help="state source to draw (default: mocap first)")
    p.add_argument("--recording-id", default=None)
    p.add_argument("--json", action="store_true", help="end with one JSON line")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        config = load_config(args.config) if args.config else None
        start = time.perf_counter()
        out = replay_to_rrd(
            args.log_dir,
            args.out,
            recording_id=args.recording_id,
            source=args.source,
            config=config,
        )
        seconds = time.perf_counter() - start
    except ConfigError as err:
        print(format_error(err), file=sys.stderr)
        return 2
    except (FlightLogError, ValueError, OSError) as err:
        print(f"replay error: {err}", file=sys.stderr)
        return 2
    contents = read_recording(out)
    figures = {
        "recording": str(out),
        "recording_id": contents.recording_id,
        "entities": len(contents.rows),
        "rows": sum(contents.rows.values()),
        "bytes": out.stat().st_size,
        "seconds": round(seconds, 3),
    }
    for key, value in figures.items():
        print(f"{key:14s} {value}")
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
