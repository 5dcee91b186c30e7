"""Thrust calibration from a short hover: ``python -m tools.calibrate_thrust CONFIG --vehicle V``.

The vehicle takes off from its pad to ``--height-m`` above it, hovers ``--hover-s`` and lands,
flown by a small bench hover controller in this process (position PID with integral action
on height, attitude to body rates, through the same encoder, cflib link and rate mode as a
flight; not the flight controller). With integral action the hover settles on the command
that holds the weight whatever the configured calibration, so over the last half of the
hover the mean thrust command c [counts] and the measured take-off mass m (the config's
``mass_kg``: weigh the vehicle) give the fit ``counts_per_newton = c / (m g)``, printed as the
vehicle's ``[vehicles.<name>.thrust]`` table (``command_map = "counts_per_newton"``); the
equivalent per-motor THRUST_MAX = 65535 / (4 counts_per_newton) is printed beside it. The
table records the firmware release and device type the vehicle reported: ``fly`` refuses
the vehicle when its firmware reports another (groundstation/preflight.py).

On a real dongle the pose comes from the config's motion-capture source; on the fake dongle
(a dry-run config) from the simulated world in this process. The emergency-stop watchdog is
fed while flying: after the run the vehicle is locked until it is rebooted (docs/hardware.md).
``--json`` adds one JSON object on the last line. Fly one vehicle at a time, with the others
off the floor area.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time

import numpy as np

from drivers import registry
from drivers.mocap.base import pose_xyzw
from drivers.radio.setpoint import Setpoint, encode_setpoint
from models import params
from models.rotation import rotation_np
from tools.radio_session import RadioSession

G = params.environment().gravity_m_s2
KP = np.array([4.0, 4.0, 6.0])  # 1/s^2
KD = np.array([3.0, 3.0, 4.0])  # 1/s
KI_Z = 2.0  # 1/s^3
K_ATT = 8.0  # rad/s per rad of tilt error
K_YAW = 2.0  # rad/s per rad of yaw
MAX_TILT = math.radians(15.0)
ZERO = Setpoint(0.0, 0.0, 0.0, 0)


class PoseSource:
    """The vehicle's position, velocity [m, m/s, world] and quaternion [qx, qy, qz, qw]."""

    def __init__(self, session: RadioSession, vehicle: str) -> None:
        self.session, self.vehicle = session, vehicle
        self.mocap = None
        if session.plant is None:
            ctx = registry.EdgeContext(None, None, session.clock)
            self.mocap = registry.mocap_source(session.config, ctx)
        self.body = session.config.vehicles[vehicle].mocap_body
        self._last: tuple[float, np.ndarray] | None = None
        self._v = np.zeros(3)

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.mocap is None:
            x = self.session.plant.true_state(self.vehicle)
            return x[0:3], x[3:6], x[6:10]
        if not self.mocap.wait_for_next_frame(0.1) or self.body not in self.mocap.rigid_bodies:
            raise RuntimeError(f"no motion-capture frame with body {self.body!r}")
        p, q = pose_xyzw(self.mocap.rigid_bodies[self.body])
        p, t = np.asarray(p), time.monotonic()
        if self._last is not None and t > self._last[0]:
            self._v = 0.7 * self._v + 0.3 * (p - self._last[1]) / (t - self._last[0])
        self._last = (t, p)
        return p, self._v, np.asarray(q)

    def close(self) -> None:
        if self.mocap is not None:
            self.mocap.close()


def hover_command(p, v, q, p_ref, integral, mass_kg):
    """(collective thrust [N], body rates [rad/s]) of the bench hover controller."""
    acc = KP * (p_ref - p) - KD * v + np.array([0.0, 0.0, KI_Z * integral + G])
    horizontal = math.hypot(acc[0], acc[1])
    limit = acc[2] * math.tan(MAX_TILT)
    if horizontal > limit > 0:
        acc[:2] *= limit / horizontal
    r = rotation_np(q)
    thrust = max(mass_kg * float(acc @ r[:, 2]), 0.0)
    b3_des = acc / np.linalg.norm(acc)
    err = r.T @ np.cross(r[:, 2], b3_des)
    yaw = math.atan2(r[1, 0], r[0, 0])
    return thrust, (K_ATT * err[0], K_ATT * err[1], -K_YAW * yaw)


def fly(session: RadioSession, vehicle: str, height_m: float, hover_s: float) -> dict:
    cfg = session.config.vehicles[vehicle]
    rate = session.config.radios[session.radio].command_rate_hz
    source = PoseSource(session, vehicle)
    link, clock = session.link, session.clock
    pad = np.asarray(cfg.pad_m, dtype=float)
    ramp_s = 2.5
    session.stream(vehicle, ZERO, 0.5)
    t0 = clock.now()
    integral, counts, heights, airborne = 0.0, [], [], False
    try:
        next_t = clock.now()
        while (t := clock.now() - t0) < 2 * ramp_s + hover_s:
            up = (
                min(t / ramp_s, 1.0)
                if t < ramp_s + hover_s
                else max(1.0 - (t - ramp_s - hover_s) / ramp_s, 0.0)
            )
            p_ref = pad + np.array([0.0, 0.0, height_m * up])
            p, v, q = source.read()
            integral = float(np.clip(integral + (p_ref[2] - p[2]) / rate, -1.5, 1.5))
            thrust, rates = hover_command(p, v, q, p_ref, integral, cfg.mass_kg)
            sp = encode_setpoint(thrust, rates, cfg.thrust)
            link.send_setpoint(vehicle, sp)
            airborne = airborne or p[2] > pad[2] + 0.05
            if ramp_s + hover_s / 2 <= t < ramp_s + hover_s:
                counts.append(sp.thrust)
                heights.append(p[2] - pad[2])
            next_t += 1.0 / rate
            clock.sleep_until(next_t)
        session.stream(vehicle, ZERO, 0.5)
    except BaseException:
        if airborne:
            link.emergency_stop(vehicle)
        raise
    finally:
        source.close()
    c = float(np.mean(counts))
    k = c / (cfg.mass_kg * G)
    return {
        "vehicle": vehicle,
        "hover_counts": c,
        "hover_height_m": float(np.mean(heights)),
        "mass_kg": cfg.mass_kg,
        "counts_per_newton": k,
        "thrust_max_per_motor_n": 65535.0 / (4.0 * k),
        "configured_counts_per_newton": cfg.thrust.newtons_to_counts(1.0),
        "firmware": link.firmware(vehicle).release or cfg.thrust.firmware,
        "device_type": link.firmware(vehicle).device_type,
        "max_thrust_per_motor_n": cfg.thrust.max_thrust_per_motor_n,
        "battery_compensated": cfg.thrust.battery_compensated,
    }


def table(fit: dict) -> str:
    return "\n".join(
        [
            f"[vehicles.{fit['vehicle']}.thrust]",
            f'firmware = "{fit["firmware"]}"',
            f'device_type = "{fit["device_type"]}"',
            f"max_thrust_per_motor_n = {fit['max_thrust_per_motor_n']:g}",
            f"battery_compensated = {'true' if fit['battery_compensated'] else 'false'}",
            'command_map = "counts_per_newton"',
            f"counts_per_newton = {fit['counts_per_newton']:.1f}"
            f"   # hover fit; THRUST_MAX equivalent {fit['thrust_max_per_motor_n']:.4f} N",
        ]
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m tools.calibrate_thrust",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("config", help="flight setup TOML")
    parser.add_argument("--vehicle", required=True, help="the vehicle to fly")
    parser.add_argument("--height-m", type=float, default=0.6, help="hover height above the pad")
    parser.add_argument("--hover-s", type=float, default=5.0, help="hover time, s")
    parser.add_argument("--json", action="store_true", help="one JSON object on the last line")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    with RadioSession(args.config, args.vehicle, emergency_stop_watchdog=True) as session:
        fit = fly(session, args.vehicle, args.height_m, args.hover_s)
    print(table(fit))
    print(
        f"# hover {fit['hover_counts']:.0f} counts at {fit['hover_height_m']:.2f} m; "
        f"configured map {fit['configured_counts_per_newton']:.1f} counts/N"
    )
    if args.json:
        print(json.dumps(fit))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
