"""Benchmark of the message codec: microseconds per VehicleState and Command.

Prints a table; with ``--json`` the last line is one JSON object of the figures.
Usage: ``python tools/bench_codec.py [--n 20000] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time

from groundstation import codec
from groundstation.messages import Command, VehicleState


def _state(seq: int) -> VehicleState:
    return VehicleState(
        t_s=seq / 120.0,
        seq=seq,
        vehicle="cf1",
        source="mocap",
        position_m=(0.1, -0.2, 1.0),
        velocity_m_s=(0.4, 0.0, 0.01),
        quaternion_xyzw=(0.0, 0.0, math.sin(0.1), math.cos(0.1)),
        body_rates_rad_s=(0.0, 0.0, 0.0),
        valid=True,
    )


def _command(seq: int) -> Command:
    return Command(
        t_s=seq / 400.0,
        seq=seq,
        vehicle="cf1",
        thrust_n=0.334,
        body_rates_rad_s=(0.1, -0.1, 0.0),
        status="ok",
        state_t_s=seq / 400.0,
    )


def _best_us(fn, n: int, repeats: int = 5) -> float:
    """Best of ``repeats`` runs of ``n`` calls, in microseconds per call."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(n):
            fn(i)
        best = min(best, time.perf_counter() - start)
    return best / n * 1e6


def measure(n: int) -> dict[str, float]:
    state, cmd = _state(1), _command(1)
    state_bytes, cmd_bytes = codec.encode(state), codec.encode(cmd)
    return {
        "vehicle_state_bytes": len(state_bytes),
        "vehicle_state_construct_us": _best_us(_state, n),
        "vehicle_state_encode_us": _best_us(lambda _: codec.encode(state), n),
        "vehicle_state_decode_us": _best_us(lambda _: codec.decode(state_bytes), n),
        "vehicle_state_round_trip_us": _best_us(lambda _: codec.decode(codec.encode(state)), n),
        "command_bytes": len(cmd_bytes),
        "command_round_trip_us": _best_us(lambda _: codec.decode(codec.encode(cmd)), n),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="calls per timed run")
    parser.add_argument("--json", action="store_true", help="end with one JSON line")
    args = parser.parse_args()
    figures = measure(args.n)
    print(f"{'figure':32s} {'value':>10s}")
    for key, value in figures.items():
        print(f"{key:32s} {value:10.2f}")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
