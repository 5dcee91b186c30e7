"""The DW constants fit (tools.identify.fit) on synthetic samples drawn from the DW model with
known constants and correlated noise: it recovers them within its intervals, the intervals
are tight, and they are calibrated (a white-noise covariance would not be)."""

import numpy as np
import pytest

from models import params
from models.downwash import pair_force_np
from tools.identify.fit import (
    DwAccelModel,
    VerticalSamples,
    fit_downwash,
    hac_covariance,
    start_values,
)

MASS = 0.034


def synthetic(dw, seed, n=1500, rho=0.8, noise=0.4, runs=15):
    """Passes of a lower vehicle below a level hoverer at the origin, one per run: a straight
    line in x from -0.15 to 0.15 m at a depth of 0.2-0.45 m and a lateral offset of 0-0.08 m
    (so the regressors vary slowly along a run, as in flight); accel = F_z / m + AR(1) noise
    (rho per sample)."""
    rng = np.random.default_rng(seed)
    per = n // runs
    n = per * runs
    segment = np.repeat(np.arange(runs), per)
    x = np.tile(np.linspace(-0.15, 0.15, per), runs)
    y = np.repeat(rng.uniform(0.0, 0.08, runs), per)
    depth = np.repeat(rng.uniform(0.2, 0.45, runs), per)
    p_low = np.stack([x, y, -depth], axis=-1)
    v_low = np.zeros((n, 3))
    v_low[:, 2] = np.repeat(rng.normal(0.0, 0.1, runs), per)
    force = pair_force_np(p_low, v_low, np.zeros(3), np.eye(3), dw)
    e = np.empty(n)
    e[0] = rng.normal()
    for i in range(1, n):
        e[i] = rho * e[i - 1] + np.sqrt(1 - rho * rho) * rng.normal()
    return VerticalSamples(
        t=np.arange(n) * 0.02,
        segment=segment,
        p_low=p_low,
        v_low=v_low,
        top_p=np.zeros((n, 1, 3)),
        top_q=np.tile([0.0, 0.0, 0.0, 1.0], (n, 1, 1)),
        top_mask=np.ones((n, 1)),
        mass=np.full(n, MASS),
        accel=force[:, 2] / MASS + noise * e,
    )


def test_recovers_the_truth_constants_from_the_controller_set_within_tight_intervals():
    truth, controller = params.downwash("truth"), params.downwash("controller")
    result = fit_downwash(synthetic(truth, 0), controller, window=25)
    assert result.converged
    for name, value in (("drag_coefficient", 1.3), ("spread", 0.0697)):
        lo, hi = result.interval95[name]
        assert lo <= value <= hi, (name, result.interval95)
        assert hi - lo < 0.25 * value, (name, result.interval95)  # not absurdly wide
        assert result.n_eff[name] < 0.5 * result.n  # rho = 0.8: far fewer than n
    assert result.rms_fit_m_s2 == pytest.approx(0.4, rel=0.1)
    assert result.rms_start_m_s2 > 1.5 * result.rms_fit_m_s2  # the controller set is off


def test_intervals_are_calibrated_over_seeds_and_white_ones_would_not_be():
    truth, controller = params.downwash("truth"), params.downwash("controller")
    covered, covered_white = 0, 0
    seeds = range(40)
    for seed in seeds:
        s = synthetic(truth, 100 + seed)
        r = fit_downwash(s, controller, window=25)
        lo, hi = r.interval95["drag_coefficient"]
        covered += lo <= 1.3 <= hi
        # the same fit with the white-noise covariance s^2 (J^T J)^-1
        values = np.array(list({**start_values(controller), **r.values}.values()))
        a, jac = DwAccelModel(s, controller)(values)
        _, white = hac_covariance(jac[:, :2], s.accel - a, s.segment, 25)
        half = 1.96 * np.sqrt(white[0, 0])
        covered_white += abs(r.values["drag_coefficient"] - 1.3) <= half
    assert covered >= 34, covered  # 95 % nominal: 38 of 40 measured
    assert covered_white <= 26, covered_white  # white intervals: 18 of 40 measured


def test_a_fixed_parameter_keeps_its_value_and_a_bias_is_found():
    truth = params.downwash("truth")
    s = synthetic(truth, 3)
    biased = VerticalSamples(**{**s.__dict__, "accel": s.accel + 0.3})
    r = fit_downwash(biased, truth, ("drag_coefficient", "bias_m_s2"), window=25)
    assert r.values["spread"] == truth.drag.spread
    lo, hi = r.interval95["bias_m_s2"]
    assert lo <= 0.3 <= hi and hi - lo < 0.3
    lo, hi = r.interval95["drag_coefficient"]
    assert lo <= 1.3 <= hi


def test_unknown_parameters_and_too_few_samples_are_refused():
    truth = params.downwash("truth")
    s = synthetic(truth, 4, n=30)
    with pytest.raises(ValueError, match="free parameters"):
        fit_downwash(s, truth, ("mass",))
    few = VerticalSamples(**{k: v[:2] for k, v in s.__dict__.items()})
    with pytest.raises(ValueError, match="cannot fix"):
        fit_downwash(few, truth, ("drag_coefficient", "spread", "bias_m_s2"))
