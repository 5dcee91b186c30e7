"""Sanity numbers of the DW model (models.downwash) for a hovering source vehicle.

Reference figures (docs/models.md), force on the lower vehicle as a fraction of its weight:
truth set 0.36 / 0.32 / 0.28 at 0.2 / 0.3 / 0.4 m directly below; controller set 0.43 / 0.36 /
0.30. The bands below are wide enough for the documented constants and would catch a unit,
sign or quadrature error.
"""

import numpy as np
import pytest

from models import params
from models.downwash import pair_force_np, pair_wrench_np, team_wrench_np

WEIGHT = params.crazyflie().mass_kg * params.environment().gravity_m_s2


def fraction_below(dz, which="truth", radial=0.0, v_low=(0.0, 0.0, 0.0)):
    """Vertical DW force on a vehicle dz below (and ``radial`` beside) a level source / weight."""
    f = pair_force_np(
        np.array([radial, 0.0, -dz]),
        np.array(v_low),
        np.zeros(3),
        np.eye(3),
        params.downwash(which),
    )
    return f[2] / WEIGHT


@pytest.mark.parametrize(
    ("which", "bands"),
    [
        ("truth", {0.2: (0.30, 0.42), 0.3: (0.26, 0.37), 0.4: (0.22, 0.33)}),
        ("controller", {0.2: (0.36, 0.50), 0.3: (0.30, 0.42), 0.4: (0.25, 0.36)}),
        ("hardware", {0.2: (0.06, 0.11), 0.3: (0.05, 0.09), 0.4: (0.04, 0.08)}),
    ],
)
def test_force_directly_below_is_a_plausible_downward_fraction_of_weight(which, bands):
    for dz, (lo, hi) in bands.items():
        frac = fraction_below(dz, which)
        assert frac < 0.0  # pushes the lower vehicle down
        assert lo < -frac < hi, (which, dz, frac)


@pytest.mark.parametrize("which", ["truth", "controller"])
def test_force_decays_with_vertical_separation_and_stays_below_weight(which):
    dz = np.linspace(0.1, 0.95, 30)
    frac = -np.array([fraction_below(d, which) for d in dz])
    assert np.all(np.diff(frac) < 0.0)
    assert frac.max() < 1.0  # never more than the source's own thrust


def test_controller_set_overestimates_the_truth_on_the_axis():
    for dz in (0.2, 0.3, 0.4):
        assert fraction_below(dz, "controller") < fraction_below(dz, "truth")


@pytest.mark.parametrize("dz", [0.2, 0.3, 0.4])
def test_radial_fall_off(dz):
    radial = np.array([0.0, 0.02, 0.05, 0.1, 0.15, 0.2])
    truth = -np.array([fraction_below(dz, "truth", r) for r in radial])
    ctrl = -np.array([fraction_below(dz, "controller", r) for r in radial])
    assert np.all(np.diff(truth) < 0.0) and np.all(np.diff(ctrl) < 0.0)
    assert truth[2] / truth[0] == pytest.approx(0.6, abs=0.1)  # half the force at a body radius
    assert truth[3] / truth[0] < 0.2  # one body length off the axis: mostly gone
    assert truth[5] / truth[0] < 0.01
    assert ctrl[3] / ctrl[0] > truth[3] / truth[0]  # the controller's jet spreads wider (S)


def test_zero_above_the_source_and_beyond_alpha():
    for offset in ([0, 0, 0.05], [0, 0, 0.3], [0.2, 0.1, 0.01], [0, 0, -1.2], [0.9, 0.0, -0.6]):
        f, t = pair_wrench_np(
            np.array(offset, float), np.zeros(3), np.zeros(3), np.eye(3), params.downwash("truth")
        )
        np.testing.assert_array_equal(f, 0.0)
        np.testing.assert_array_equal(t, 0.0)


def test_a_lower_vehicle_rising_into_the_jet_feels_more_force():
    still = fraction_below(0.3)
    rising = fraction_below(0.3, v_low=(0.0, 0.0, 0.5))
    sinking = fraction_below(0.3, v_low=(0.0, 0.0, -0.5))
    assert rising < still < sinking < 0.0


def test_torque_tips_an_offset_vehicle_away_from_the_jet_axis():
    p = params.downwash("truth")
    _, torque = pair_wrench_np(np.array([0.04, 0.0, -0.3]), np.zeros(3), np.zeros(3), np.eye(3), p)
    # the -x edge, nearer the axis, is pushed down harder: a rotation about -y
    assert torque[1] < 0.0 and abs(torque[0]) < 1e-12
    _, centred = pair_wrench_np(np.array([0.0, 0.0, -0.3]), np.zeros(3), np.zeros(3), np.eye(3), p)
    assert np.abs(centred).max() < 1e-9


def test_team_sum_sees_only_vehicles_above():
    p = params.downwash("truth")
    pos = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.8], [0.0, 0.0, 0.6]])
    forces, _ = team_wrench_np(pos, np.zeros((3, 3)), np.broadcast_to(np.eye(3), (3, 3, 3)), p)
    assert np.array_equal(forces[0], np.zeros(3))  # top: nothing above
    assert forces[2, 2] < forces[1, 2] < 0.0  # bottom: two jets above
