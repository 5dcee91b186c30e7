"""Tracking sanity: a hovering vehicle under nominal MPC takes a 1 m step in x and in z on the
mock plant with its disturbances off (rate loop, motors, mocap and radio delays still on).

    python -m tools.step_response [--json]

Prints how long each step takes until the position error stays below 5 cm.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np

from drivers.radio.setpoint import ThrustCalibration, encode_setpoint
from groundstation.control.controller import VehicleController
from groundstation.control.settings import ControllerSettings
from models import params
from models.plant.plant import Plant
from models.plant.settings import PlantSettings
from models.plant.vehicle import VehicleSpec
from models.state import POS, QUAT, VEL

START = np.array([0.0, 0.0, 1.0])
TOLERANCE_M = 0.05


def undisturbed() -> PlantSettings:
    s = PlantSettings()
    return replace(
        s,
        downwash=replace(s.downwash, enabled=False),
        turbulence=replace(s.turbulence, enabled=False),
        below=replace(s.below, enabled=False),
        ground_effect=replace(s.ground_effect, enabled=False),
        mocap=replace(s.mocap, position_noise_m=0.0, attitude_noise_rad=0.0),
        radio=replace(s.radio, loss_probability=0.0, jitter_s=0.0),
    )


def step(target: np.ndarray, seconds: float = 3.0, rate_hz: float = 200.0) -> float:
    """Settling time [s] of a step from START to target (inf if it never settles)."""
    vp = params.crazyflie()
    cal = ThrustCalibration("2026.04", vp.max_thrust_per_motor_n)
    settings = undisturbed()
    plant = Plant(settings, [VehicleSpec("cf", vp, cal, tuple(START))])
    ctrl = VehicleController("cf", ControllerSettings(variant="mpc"), vp.mass_kg, 1 / rate_hz)
    delay = settings.mocap.latency_s + settings.radio.latency_s
    n = ctrl.settings.horizon_steps
    state, cstate = plant.initial_state(airborne=True), ctrl.initial_state()
    history: list[np.ndarray] = []
    times, errors = [], []
    for k in range(int(seconds * rate_hz)):
        t = k / rate_hz
        x = plant.true_state(state, "cf")
        history.append(x)
        lagged = history[max(0, len(history) - 1 - round(delay * rate_hz))]
        own = np.r_[lagged[POS], lagged[VEL], lagged[QUAT]]
        ref = np.tile(np.r_[target, 0.0, 0.0, 0.0], (n + 1, 1))
        cstate, out = ctrl.step(cstate, own, [], t, ref)
        sp = encode_setpoint(float(out.u[0]), tuple(out.u[1:]), cal)
        state, _ = plant.step(state, {"cf": sp}, t + 1 / rate_hz)
        times.append(t)
        errors.append(float(np.linalg.norm(x[POS] - target)))
    times, errors = np.array(times), np.array(errors)
    outside = times[errors > TOLERANCE_M]
    if errors[-1] > TOLERANCE_M:
        return float("inf")
    return float(outside.max()) + 1 / rate_hz if outside.size else 0.0


def settle_times() -> dict[str, float]:
    return {
        "x_step_1m_settle_s": step(START + [1.0, 0.0, 0.0]),
        "z_step_1m_settle_s": step(START + [0.0, 0.0, 1.0]),
        "hover_settle_s": step(START),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = settle_times()
    for key, value in result.items():
        print(f"{key:22} {value:6.2f}")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
