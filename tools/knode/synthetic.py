"""Synthetic flight logs for developing and testing the trainer without the closed-loop simulator.

Two vehicles integrated with the nominal model plus the *truth* DW force (numpy forms, RK4 at
2 ms, commanded body rates followed exactly), each flown by a small geometric position
controller, logged in the flight-log format. Not training data for the shipped model: that
comes from ``tools/record_training.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models import params
from models.downwash import team_wrench_np
from models.flightlog import FlightLogWriter, flight_meta
from models.integrators import rk4
from models.nominal import f_nom_np
from models.rotation import quat_multiply_np, rotation_np

_KP, _KD, _KATT = 6.0, 4.0, 8.0


def _command(x, p_ref, v_ref, mass, g):
    """Thrust [N] and body rates [rad/s] of a PD position loop with a quaternion attitude loop."""
    a_des = _KP * (p_ref - x[0:3]) + _KD * (v_ref - x[3:6]) + np.array([0.0, 0.0, g])
    z_des = a_des / np.linalg.norm(a_des)
    rot = rotation_np(x[6:10])
    thrust = mass * float(a_des @ rot[:, 2])
    axis = np.cross([0.0, 0.0, 1.0], z_des)
    s, c = np.linalg.norm(axis), z_des[2]
    half = 0.5 * np.arctan2(s, c)
    q_des = np.r_[axis / max(s, 1e-12) * np.sin(half), np.cos(half)]
    q_inv = x[6:10] * np.array([-1.0, -1.0, -1.0, 1.0])
    q_err = quat_multiply_np(q_inv, q_des)
    rates = 2.0 * _KATT * np.sign(q_err[3] + 1e-12) * q_err[:3]
    return np.r_[thrust, rates]


def synthesise_flight(
    directory: str | Path,
    scenario: str,
    separation_m: float,
    speed_m_s: float = 0.4,
    duration_s: float = 4.0,
    sample_period_s: float = 0.01,
    physics_step_s: float = 0.002,
    seed: int = 0,
    noise_m_s: float = 0.0,
    dw_set: str = "truth",
    low_thrust_gain: float = 1.0,
) -> Path:
    """``scenario``: "static_top" (top hovers, the lower flies a line beneath) or "stacked"
    (both move together). Velocities get white noise of ``noise_m_s`` when logged; ``dw_set``
    names the DW constant set of the simulated world; the lower vehicle's rotors give
    ``low_thrust_gain`` times the thrust it commands (and logs)."""
    vp, env = params.crazyflie(), params.environment()
    truth = params.downwash(dw_set)
    m, g = vp.mass_kg, env.gravity_m_s2
    rng = np.random.default_rng(seed)
    names = ("top", "low")
    half = 0.5 * speed_m_s * duration_s
    start = {"top": np.array([0.0, 0.0, 1.0 + separation_m]), "low": np.array([-half, 0, 1.0])}
    if scenario == "static_top":
        moving = {"top": False, "low": True}
    elif scenario == "stacked":
        moving = {"top": True, "low": True}
        start["top"][0] = -half
    else:
        raise ValueError(f"unknown scenario {scenario!r}")
    x = {n: np.r_[start[n], np.zeros(3), 0, 0, 0, 1.0] for n in names}
    meta = flight_meta(
        Path(directory).name,
        {n: {"mass_kg": m, "radio": f"synthetic://{n}"} for n in names},
        formation={"name": scenario, "separation_m": separation_m, "speed_m_s": speed_m_s},
        controllers={n: "synthetic_pd" for n in names},
        sample_period_s=sample_period_s,
        seed=seed,
    )
    n_sub = round(sample_period_s / physics_step_s)

    def f(xs, us):
        rot = rotation_np(xs[:, 6:10])
        force, _ = team_wrench_np(xs[:, 0:3], xs[:, 3:6], rot, truth)
        return f_nom_np(xs, us, m, g, force / m)

    with FlightLogWriter(directory, "synthetic", meta=meta) as log:
        for k in range(round(duration_s / sample_period_s)):
            t = k * sample_period_s
            u = {}
            for n in names:
                v_ref = np.array([speed_m_s, 0, 0]) if moving[n] else np.zeros(3)
                p_ref = start[n] + v_ref * t
                u[n] = _command(x[n], p_ref, v_ref, m, g)
                noisy_v = x[n][3:6] + noise_m_s * rng.normal(size=3)
                log.append_state(t, n, x[n][0:3], noisy_v, x[n][6:10], u[n][1:4], "plant")
                log.append_command(t, n, u[n][0], u[n][1:4], "ok", t)
                log.append_reference(t, n, p_ref, v_ref)
            xs = np.stack([x[n] for n in names])
            us = np.stack([u[n] for n in names])
            us[1, 0] *= low_thrust_gain
            for _ in range(n_sub):
                xs = rk4(f, xs, us, physics_step_s)
                xs[:, 6:10] /= np.linalg.norm(xs[:, 6:10], axis=1, keepdims=True)
            x = dict(zip(names, xs, strict=True))
    return Path(directory)
