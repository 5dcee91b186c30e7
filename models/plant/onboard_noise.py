"""Random disturbances of one vehicle: gyro noise and vibration, room air (casadi and numpy).

- Gyro (``[plant.imu]``): the firmware's rate PID tracks the gyro, not the true body rate.
  Its error is white at the aero rate, e = sigma n, sigma = sqrt(s_g^2 + (s_v T / m g)^2)
  per body axis: s_g the sensor's own noise (Bosch BMI088 datasheet: 0.014 deg/s/sqrt(Hz),
  0.004 rad/s over a 250 Hz band), s_v the motors' vibration at hover, growing with the rotor
  forces (0.05 rad/s at hover: an assumption; the firmware low-passes the gyro at 80 Hz,
  sensors_bmi088_bmp3xx.c, so what passes is of this order, to be logged on a vehicle with
  ``gyro.x``). The accelerometer feeds only the onboard attitude estimate, which the plant's
  firmware does not model (its level and angle modes use the true attitude), so its noise
  has no consumer here.
- Room air (``[plant.ambient]``): a force on each vehicle alone, per world axis sigma_F a,
  a a unit Ornstein-Uhlenbeck process of correlation time tau_a; it rides on the plant's
  pair-gust array, whose diagonal (pair (i, i)) no pair model uses.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from models.plant.layout import GUST_CHANNELS
from models.plant.settings import AmbientSettings, ImuSettings, PlantSettings


def draws_noise(settings: PlantSettings) -> bool:
    """Whether an aero tick draws standard normals (the pair turbulence or these)."""
    return settings.turbulence.enabled or settings.ambient.enabled or settings.imu.enabled


def noise_size(settings: PlantSettings, n: int) -> int:
    """Standard normals per aero tick: the gust array's, plus 3 per vehicle for the gyro."""
    return n * n * GUST_CHANNELS + (3 * n if settings.imu.enabled else 0)


def gust_decay(settings: PlantSettings, n: int, dt_aero: float) -> np.ndarray:
    """phi per gust channel over one aero period: the pair turbulence's correlation time off
    the diagonal, the ambient air's on it."""
    phi = np.full(
        n * n * GUST_CHANNELS, math.exp(-dt_aero / settings.turbulence.correlation_time_s)
    )
    if settings.ambient.enabled:
        ambient = math.exp(-dt_aero / settings.ambient.correlation_time_s)
        for i in range(n):
            k = GUST_CHANNELS * (i * n + i)
            phi[k : k + GUST_CHANNELS] = ambient
    return phi


def ambient_index(i: int, n: int) -> slice:
    """The gust channels that carry vehicle i's ambient air."""
    k = GUST_CHANNELS * (i * n + i)
    return slice(k, k + GUST_CHANNELS)


def gyro_sigma_np(thrust_n: float, weight_n: float, s: ImuSettings) -> float:
    """Standard deviation of the gyro error per axis [rad/s] at collective thrust [N]."""
    vib = s.vibration_at_hover_rad_s * max(thrust_n, 0.0) / weight_n
    return math.sqrt(s.gyro_noise_rad_s**2 + vib * vib)


def gyro_error_sym(normals: ca.SX, thrust_n, weight_n: float, s: ImuSettings) -> ca.SX:
    """Gyro error [rad/s] (3) for three standard normals (casadi form of gyro_sigma_np)."""
    vib = s.vibration_at_hover_rad_s * ca.fmax(thrust_n, 0.0) / weight_n
    return ca.sqrt(s.gyro_noise_rad_s**2 + vib * vib) * normals


def ambient_force(gusts, s: AmbientSettings):
    """Ambient force [N, world] (3) from a vehicle's three unit OU values (numpy or casadi)."""
    return s.force_n * gusts
