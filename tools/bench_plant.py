"""Benchmark of the mock plant: simulated seconds per wall second at 1 kHz physics.

For 3 and 10 vehicles (a loose stack, so every pair's downwash is evaluated), hover setpoints,
default truth aerodynamics and turbulence, for each backend ("vm": casadi's virtual machine;
"jit": generated C, compiled once and cached) and two call patterns: ``400hz`` (one ``step``
per 2.5 ms with a setpoint to every vehicle, as a closed loop at the paper's radio rate calls
it) and ``bulk`` (one ``step`` per 0.1 s, the physics alone). Build time is the plant's
construction (for "jit" the first construction compiles; later ones load the cached library).

Prints a table; with ``--json`` the last line is one JSON object of the figures.
Usage: ``python -m tools.bench_plant [--seconds 2] [--backends vm jit] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import time

from drivers.radio.setpoint import ThrustCalibration, encode_setpoint
from models import params
from models.plant.compiled import compiler_available
from models.plant.plant import Plant
from models.plant.settings import PlantSettings
from models.plant.vehicle import VehicleSpec


def _plant(n: int, backend: str) -> tuple[Plant, float]:
    vp, cal = params.crazyflie(), ThrustCalibration("2026.04", 0.18)
    specs = [
        VehicleSpec(f"cf{i + 1}", vp, cal, (0.12 * (i % 3), 0.12 * (i // 3 % 3), 0.6 + 0.25 * i))
        for i in range(n)
    ]
    start = time.perf_counter()
    plant = Plant(PlantSettings(backend=backend), specs)
    return plant, time.perf_counter() - start


def _rate(plant: Plant, seconds: float, period: float) -> float:
    vp = params.crazyflie()
    sp = encode_setpoint(vp.mass_kg * 9.81, (0.0, 0.0, 0.0), ThrustCalibration("2026.04", 0.18))
    setpoints = {name: sp for name in plant.names}
    state = plant.initial_state(airborne=True)
    start = time.perf_counter()
    while state.t_s < seconds - 1e-9:
        state, _ = plant.step(state, setpoints, state.t_s + period)
    return seconds / (time.perf_counter() - start)


def measure(seconds: float, backends: list[str]) -> dict[str, float]:
    figures: dict[str, float] = {}
    for backend in backends:
        for n in (3, 10):
            plant, build_s = _plant(n, backend)
            figures[f"{backend}_{n}_build_s"] = build_s
            figures[f"{backend}_{n}_400hz_x_realtime"] = _rate(plant, seconds, 0.0025)
            figures[f"{backend}_{n}_bulk_x_realtime"] = _rate(plant, seconds, 0.1)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--backends", nargs="+", default=["vm", "jit"], choices=["vm", "jit"])
    parser.add_argument("--json", action="store_true", help="end with one JSON line")
    args = parser.parse_args()
    backends = [b for b in args.backends if b == "vm" or compiler_available()]
    figures = measure(args.seconds, backends)
    print(
        f"{'backend':8s} {'vehicles':>8s} {'build s':>8s} {'400 Hz x rt':>12s} {'bulk x rt':>10s}"
    )
    for backend in backends:
        for n in (3, 10):
            build, loop, bulk = (
                figures[f"{backend}_{n}_{k}"]
                for k in ("build_s", "400hz_x_realtime", "bulk_x_realtime")
            )
            print(f"{backend:8s} {n:8d} {build:8.2f} {loop:12.1f} {bulk:10.1f}")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
