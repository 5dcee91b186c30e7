"""Least-squares fit of the DW constants to vertical-acceleration residuals (pure: arrays in,
a :class:`FitResult` out).

The model of sample i (world frame, z up, m/s^2):

    a_i = sum_k gate F_z(p_i, v_i, p_k, q_k; C_D, S, B d, z0) / m_i + bias

with F_z the vertical DW force of source k on vehicle i (models.downwash.pair_force_ca, the
KNODE-DW paper section II-A eqs. 4-7). F_z is linear in C_D and nonlinear in S, B d and z0:
the fit is Levenberg-Marquardt (Marquardt's diagonal scaling) with the Jacobian from casadi's
AD, over the free subset of (C_D, S, B d, z0, bias); the others stay at their given values.

Intervals: residuals at 100 s of Hz are far from independent (turbulence of 0.05 s, the
velocity filter, the differentiation), so the covariance of the estimate is Newey and West's
(Econometrica 55(3), 1987): (J^T J)^-1 Omega (J^T J)^-1, Omega the Bartlett-weighted sum of
the lagged score products within each contiguous run, over a lag window of a few correlation
times. It assumes residuals uncorrelated beyond the window (and between runs), not
independent samples. ``n_eff`` restates it per parameter: the number of independent samples
that would give the same variance with s^2 (J^T J)^-1. 95 % intervals are +-1.96 sigma
(normal approximation).
They cover noise only: not a wrong model family, nor errors of the nominal model and the
thrust map taken as known (those show as a residual the fit cannot explain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache

import casadi as ca
import numpy as np

from models.downwash import pair_force_ca
from models.params import DownwashParams, DragSet

PARAMETERS = ("drag_coefficient", "spread", "b_d", "z0", "bias_m_s2")
"""Every constant the fit can free, in this order."""
Z95 = 1.959964  # two-sided 95 % quantile of the standard normal


@dataclass(frozen=True)
class VerticalSamples:
    """Samples of vehicles in downwash; n samples, K sources each (world frame, SI).

    ``accel`` is the measured vertical acceleration minus the nominal model's (gravity and
    the applied thrust) [m/s^2]; the state is the interval's midpoint; ``segment`` numbers
    runs of consecutive samples (one flight, one vehicle, no gap), in time order."""

    t: np.ndarray  # (n,) [s]
    segment: np.ndarray  # (n,) int
    p_low: np.ndarray  # (n, 3) [m]
    v_low: np.ndarray  # (n, 3) [m/s]
    top_p: np.ndarray  # (n, K, 3) [m]
    top_q: np.ndarray  # (n, K, 4) xyzw
    top_mask: np.ndarray  # (n, K) 1 where the source's state is known
    mass: np.ndarray  # (n,) [kg]
    accel: np.ndarray  # (n,) [m/s^2]

    def __len__(self) -> int:
        return int(self.accel.shape[0])


@dataclass(frozen=True)
class FitResult:
    """The fitted constants (all five, the free ones estimated) and their statistics."""

    free: tuple[str, ...]
    values: dict[str, float]  # every parameter of PARAMETERS
    std: dict[str, float]  # free parameters: standard deviations (Newey-West)
    interval95: dict[str, tuple[float, float]]
    correlation: np.ndarray  # (p, p) of the free parameters
    n: int
    n_eff: dict[str, float]  # free parameters: independent samples giving the same interval
    window: int  # Newey-West lag window [samples]
    rms_data_m_s2: float  # rms of the residual accelerations with no DW term
    rms_start_m_s2: float  # with the starting constants
    rms_fit_m_s2: float  # with the fitted constants: what the DW model cannot explain
    iterations: int
    converged: bool

    @property
    def explained(self) -> float:
        """Fraction of the residual acceleration's mean square the fit explains."""
        return 1.0 - (self.rms_fit_m_s2 / self.rms_data_m_s2) ** 2 if self.rms_data_m_s2 else 0.0


def start_values(dw: DownwashParams) -> dict[str, float]:
    """The five parameters of a constant set (bias 0)."""
    return {
        "drag_coefficient": dw.drag.drag_coefficient,
        "spread": dw.drag.spread,
        "b_d": dw.jet.b_d,
        "z0": dw.jet.z0,
        "bias_m_s2": 0.0,
    }


@cache
def _pair_function(base: DownwashParams) -> ca.Function:
    """(theta = [C_D, S, B d, z0], p_low, v_low, p_top, q_top) -> (F_z [N], dF_z/dtheta)."""
    th = ca.SX.sym("theta", 4)
    p_low, v_low, p_top = (ca.SX.sym(n, 3) for n in ("p_low", "v_low", "p_top"))
    q_top = ca.SX.sym("q_top", 4)
    p = replace(base, jet=replace(base.jet, b_d=th[2], z0=th[3]), drag=DragSet(th[0], th[1]))
    fz = pair_force_ca(p_low, v_low, p_top, q_top, p)[2]
    return ca.Function("dw_fz", [th, p_low, v_low, p_top, q_top], [fz, ca.jacobian(fz, th)])


class DwAccelModel:
    """a_i(theta) and its Jacobian for a fixed set of samples (the pairs built once)."""

    def __init__(self, samples: VerticalSamples, base: DownwashParams) -> None:
        self.n = len(samples)
        self.sample, k = np.nonzero(samples.top_mask > 0.0)
        self.weight = 1.0 / samples.mass[self.sample]
        self.args = [
            samples.p_low[self.sample].T,
            samples.v_low[self.sample].T,
            samples.top_p[self.sample, k].T,
            samples.top_q[self.sample, k].T,
        ]
        self.fn = _pair_function(base).map(max(self.sample.size, 1))

    def __call__(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """values: the five parameters; returns a (n,), da/dvalues (n, 5)."""
        jac = np.zeros((self.n, 5))
        jac[:, 4] = 1.0
        if self.sample.size == 0:
            return np.full(self.n, values[4]), jac
        fz, dfz = self.fn(values[:4], *self.args)
        fz = np.asarray(fz).ravel() * self.weight
        dfz = np.asarray(dfz).reshape(-1, 4) * self.weight[:, None]
        a = np.bincount(self.sample, fz, self.n) + values[4]
        for j in range(4):
            jac[:, j] = np.bincount(self.sample, dfz[:, j], self.n)
        return a, jac


def hac_covariance(
    jac: np.ndarray, residual: np.ndarray, segment: np.ndarray, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """Newey-West covariance of the least-squares estimate and the white-noise one (both
    (p, p)): (J^T J)^-1 Omega (J^T J)^-1 with Omega the Bartlett-weighted sum over lags
    0..window of the score products g_i g_(i-k)^T, g_i = J_i r_i, pairs within one run of
    ``segment`` only; and s^2 (J^T J)^-1, s^2 = RSS / (n - p)."""
    n, p = jac.shape
    g = jac * residual[:, None]
    omega = g.T @ g
    for k in range(1, min(window, n - 1) + 1):
        same = segment[k:] == segment[:-k]
        if not np.any(same):
            break
        gamma = g[k:][same].T @ g[:-k][same]
        omega += (1.0 - k / (window + 1.0)) * (gamma + gamma.T)
    inv = _inverse_normal(jac)
    white = inv * float(residual @ residual) / (n - p)
    return inv @ omega @ inv * n / (n - p), white


def _feasible(v: np.ndarray) -> bool:
    return v[0] >= 0.0 and v[1] > 0.0 and v[2] > 0.0 and v[3] < 0.0


def fit_downwash(
    samples: VerticalSamples,
    base: DownwashParams,
    free: tuple[str, ...] = ("drag_coefficient", "spread"),
    start: dict[str, float] | None = None,
    window: int = 25,
    max_iterations: int = 60,
    tolerance: float = 1e-9,
) -> FitResult:
    """Fit the ``free`` parameters (names of PARAMETERS) to ``samples``; the others keep the
    values of ``start`` (default: ``base``'s constants, bias 0). ``window``: the lag window
    of the covariance [samples], a few correlation times of the residuals."""
    unknown = [f for f in free if f not in PARAMETERS]
    if unknown or not free:
        raise ValueError(f"free parameters must be among {PARAMETERS}, not {free}")
    if len(samples) <= len(free):
        raise ValueError(f"{len(samples)} samples cannot fix {len(free)} parameters")
    cols = [PARAMETERS.index(f) for f in free]
    values = np.array([(start or start_values(base))[p] for p in PARAMETERS], dtype=float)
    model = DwAccelModel(samples, base)
    y = samples.accel
    a, jac = model(values)
    rss = float(np.sum((y - a) ** 2))
    rms_start = math.sqrt(rss / len(y))
    mu, converged, it = 1e-3, False, 0
    for it in range(1, max_iterations + 1):  # noqa: B007 (reported)
        j = jac[:, cols]
        r = y - a
        jtj, jtr = j.T @ j, j.T @ r
        scale = np.maximum(np.diag(jtj), 1e-300)
        improved = False
        while mu < 1e12:
            step = np.linalg.solve(jtj + mu * np.diag(scale), jtr)
            trial = values.copy()
            trial[cols] += step
            if _feasible(trial):
                a_t, jac_t = model(trial)
                rss_t = float(np.sum((y - a_t) ** 2))
                if rss_t <= rss:
                    improved = True
                    break
            mu *= 4.0
        if not improved:
            converged = True  # no descent direction left at this precision
            break
        change = rss - rss_t
        values, a, jac, rss = trial, a_t, jac_t, rss_t
        mu = max(mu / 3.0, 1e-9)
        if change <= tolerance * rss:
            converged = True
            break
    residual = y - a
    n = len(y)
    cov, white = hac_covariance(jac[:, cols], residual, samples.segment, window)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        n_eff = n * np.diag(white) / np.diag(cov)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    names = [PARAMETERS[c] for c in cols]
    est = {name: float(values[c]) for name, c in zip(names, cols, strict=True)}
    return FitResult(
        free=tuple(names),
        values={name: float(v) for name, v in zip(PARAMETERS, values, strict=True)},
        std=dict(zip(names, map(float, std), strict=True)),
        interval95={
            name: (est[name] - Z95 * float(s), est[name] + Z95 * float(s))
            for name, s in zip(names, std, strict=True)
        },
        correlation=corr,
        n=n,
        n_eff=dict(zip(names, map(float, n_eff), strict=True)),
        window=window,
        rms_data_m_s2=float(np.sqrt(np.mean(y * y))),
        rms_start_m_s2=rms_start,
        rms_fit_m_s2=math.sqrt(rss / n),
        iterations=it,
        converged=converged,
    )


def _inverse_normal(j: np.ndarray) -> np.ndarray:
    """(J^T J)^-1 through column scaling (the parameters differ by orders of magnitude); an
    unidentifiable direction gives infinite variances rather than a silent pseudo-inverse."""
    norm = np.linalg.norm(j, axis=0)
    if np.any(norm == 0.0):
        return np.full((j.shape[1],) * 2, np.inf)
    js = j / norm
    u, s, vt = np.linalg.svd(js, full_matrices=False)
    if s[-1] < 1e-10 * s[0]:
        return np.full((j.shape[1],) * 2, np.inf)
    inv = (vt.T / s**2) @ vt
    return inv / np.outer(norm, norm)
