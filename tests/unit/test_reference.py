"""Formation references: continuous, velocity is the derivative of position, phases in order,
unreachable plans refused before flight."""

from dataclasses import replace

import numpy as np
import pytest

from groundstation.config import load_config
from groundstation.control.reference import PHASES, Limits, PlanError, team_references

CONFIG = load_config("config/tight_istack.toml")


@pytest.fixture(scope="module")
def refs():
    return team_references(CONFIG)


def test_positions_are_continuous_and_velocity_is_their_derivative(refs):
    dt = 1e-3
    for ref in refs.values():
        t = np.arange(0.0, ref.duration_s + 0.5, dt)
        s = ref.sample(t)
        assert np.max(np.abs(np.diff(s[:, :3], axis=0))) < 2.0 * dt  # no jumps (< 2 m/s)
        numeric = np.gradient(s[:, :3], dt, axis=0)
        np.testing.assert_allclose(numeric[1:-1], s[1:-1, 3:], atol=2e-3)


def test_phases_visit_pad_slot_end_and_landing_spot(refs):
    for name, ref in refs.items():
        ph = ref.phase_times
        assert list(ph) == list(PHASES)

        def at(t, ref=ref):
            return ref.sample(np.array([t]))[0]

        np.testing.assert_allclose(at(0.0)[:3], CONFIG.vehicles[name].pad_m)
        np.testing.assert_allclose(at(ph["settle"][0] + 0.1)[:3], CONFIG.start_position(name))
        np.testing.assert_allclose(at(ph["hold"][0] + 0.1)[:3], CONFIG.end_position(name))
        np.testing.assert_allclose(at(ph["land"][1] + 1.0)[:3], ref.landing_spot)
        assert ref.phase_at(ph["traverse"][0] + 0.01) == "traverse"
        assert ref.phase_at(ref.duration_s + 0.1) == "done"


def test_traverse_cruises_at_the_configured_speed(refs):
    ref = refs["cf2"]
    start, stop = ref.phase_times["traverse"]
    v = ref.sample(np.linspace(start + ref.ramp_s, stop - ref.ramp_s, 50))[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), CONFIG.trajectory.speed_m_s)


def test_a_too_fast_take_off_is_refused_before_flight():
    fast = replace(CONFIG, trajectory=replace(CONFIG.trajectory, takeoff_s=1.0))
    with pytest.raises(PlanError, match="take-off climb"):
        for ref in team_references(fast).values():
            ref.check(Limits())


def test_a_slot_below_the_floor_is_refused():
    ref = next(iter(team_references(CONFIG).values()))
    low = replace(ref, start=np.r_[ref.start[:2], -0.2])
    with pytest.raises(PlanError, match="minimum height"):
        low.check(Limits())


def test_the_tabulated_reference_matches_the_exact_one(refs):
    from groundstation.control.reference import ReferenceTable

    ref = refs["cf3"]
    table = ReferenceTable.of(ref)
    t = np.random.default_rng(0).uniform(-1.0, ref.duration_s + 1.0, 500)
    np.testing.assert_allclose(table.sample(t)[:, :3], ref.sample(t)[:, :3], atol=1e-6)
    np.testing.assert_allclose(table.sample(t)[:, 3:], ref.sample(t)[:, 3:], atol=1e-3)


@pytest.mark.parametrize("dt", [1e-3, 2e-3])
def test_the_thinned_table_reads_as_the_whole_grid(refs, dt):
    """Dropping the grid points that lie on a line with their neighbours changes nothing a
    reader sees: the same linear interpolation as on the whole grid, to rounding."""
    from groundstation.control.reference import ReferenceTable

    ref = refs["cf3"]
    table = ReferenceTable.of(ref, dt=dt)
    grid = np.arange(0.0, ref.duration_s + 2.0, dt)
    full = ref.sample(grid)
    assert table.times.size < 0.8 * grid.size  # the holds and the cruise are thinned
    t = np.r_[np.random.default_rng(1).uniform(-1.0, ref.duration_s + 3.0, 2000), grid[::7]]
    whole = np.stack([np.interp(t, grid, full[:, c]) for c in range(6)], axis=1)
    assert np.max(np.abs(table.sample(t) - whole)) < 1e-9
    horizon = 4.2 + 0.05 * np.arange(21)  # a horizon as the loop reads it
    assert np.max(np.abs(table.sample(horizon) - ref.sample(horizon))) < 1e-6


def test_a_long_hold_costs_no_more_table_than_its_manoeuvres(refs):
    """A 1 h hold (the soak's flight) keeps a knot a second, not 3.6 million grid points."""
    from groundstation.control.reference import ReferenceTable

    short, long = refs["cf1"], replace(refs["cf1"], hold_s=3600.0)
    n_short = ReferenceTable.of(short).times.size
    table = ReferenceTable.of(long)
    assert table.times.size < n_short + 3700
    t = np.r_[np.linspace(0.0, long.duration_s + 1.0, 5001), long.duration_s - np.r_[0.0:3.0:0.01]]
    np.testing.assert_allclose(table.sample(t)[:, :3], long.sample(t)[:, :3], atol=1e-6)
