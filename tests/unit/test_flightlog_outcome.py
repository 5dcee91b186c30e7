"""models.flightlog.outcome on a written log: final heights, the climb after a time, the
closest approach of two centres, the worst touchdown speed."""

import numpy as np
import pytest

from models.flightlog import FlightLogWriter, outcome
from tests.unit.test_flightlog import meta

Q = (0.0, 0.0, 0.0, 1.0)


@pytest.fixture
def tracks(tmp_path):
    """cf1 hovers at 1 m, climbs 0.2 m at t = 1..2 s; cf3 at 0.7 m comes 0.12 m under cf1
    at t = 1.5 s, then falls to its floor (z = 0.1) at 2 m/s."""
    with FlightLogWriter(tmp_path, "sim", meta=meta()) as w:
        for k in range(31):
            t = 0.1 * k
            z1 = 1.0 + 0.2 * min(max(t - 1.0, 0.0), 1.0)
            z3, vz3 = (0.7, 0.0) if t < 2.0 else (max(0.1, 0.7 - 2.0 * (t - 2.0)), -2.0)
            x3 = 0.12 if abs(t - 1.5) < 1e-9 else 0.5
            w.append_state(t, "cf1", (0.0, 0.0, z1), (0.0, 0.0, 0.0), Q, source="plant")
            w.append_state(t, "cf3", (x3, 0.0, z3), (0.0, 0.0, vz3), Q, source="plant")
            w.append_state(t, "cf3", (9.0, 9.0, 9.0), (0.0, 0.0, 0.0), Q, source="mocap")
    return outcome.truth(tmp_path)


def test_heights_climb_and_floor(tracks):
    assert outcome.final_heights(tracks) == pytest.approx({"cf1": 1.2, "cf3": 0.1})
    assert outcome.heights_at(tracks, 0.95)["cf1"] == pytest.approx(1.0)
    assert outcome.worst_climb(tracks, 0.5) == pytest.approx(0.2)
    assert outcome.worst_climb(tracks, 2.5) == pytest.approx(0.0)
    assert outcome.on_the_floor(tracks, {"cf1": 1.2, "cf3": 0.1})
    assert not outcome.on_the_floor(tracks)  # cf1 is 1.2 m above a floor at 0


def test_closest_approach_uses_the_plant_truth_only(tracks):
    gap = float(np.hypot(0.12, 1.1 - 0.7))
    assert outcome.closest_approach(tracks) == pytest.approx(gap)
    assert outcome.closest_approach(tracks, after_s=1.6) == pytest.approx(np.hypot(0.5, 0.42))


def test_impact_speed_is_measured_at_each_vehicles_floor(tracks):
    assert outcome.worst_impact_speed(tracks, {"cf1": 1.2, "cf3": 0.1}) == pytest.approx(2.0)
    assert outcome.worst_impact_speed(tracks) == 0.0  # nobody within 3 cm of z = 0
