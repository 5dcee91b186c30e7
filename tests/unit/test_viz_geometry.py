"""Shapes of the 3D view: the downwash cone follows the DW jet model; the blueprint names
every time-series panel."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.viz import flight_blueprint, geometry, paths
from models import params
from models.downwash import jet_speed


@pytest.mark.parametrize("which", ["truth", "controller"])
def test_cone_radius_is_where_the_jet_speed_halves(which):
    p = params.downwash(which)
    depths = np.array([0.0, 0.1, 0.3, 0.6])
    radii = geometry.jet_half_width_m(depths, p)
    np.testing.assert_allclose(jet_speed(depths, radii, p), 0.5 * jet_speed(depths, 0.0, p))
    assert np.all(np.diff(radii) > 0.0)


def test_cone_hangs_below_the_body_down_to_its_depth():
    p = params.downwash("controller")
    strips = geometry.downwash_cone(p, depth_m=0.6, rings=4, sides=16)
    assert len(strips) == 4 + 8
    points = np.vstack(strips)
    assert points[:, 2].max() == 0.0 and points[:, 2].min() == pytest.approx(-0.6)
    bottom = strips[3]
    np.testing.assert_allclose(
        np.hypot(bottom[:, 0], bottom[:, 1]), geometry.jet_half_width_m(0.6, p)
    )
    with pytest.raises(ValueError):
        geometry.downwash_cone(p, depth_m=0.0)


def test_arms_span_the_body_length_on_the_diagonals():
    arms = geometry.body_arms(0.1)
    q = arms["quaternions"][0]
    yaw = 2.0 * np.arctan2(q[2], q[3])
    assert yaw == pytest.approx(np.pi / 4)
    assert arms["half_sizes"][0][0] == pytest.approx(0.05)


def test_colours_are_distinct_for_a_team():
    assert len({geometry.color_of(i) for i in range(len(geometry.PALETTE))}) == len(
        geometry.PALETTE
    )


def _views(container):
    for item in container.contents:
        if hasattr(item, "origin"):
            yield item
        else:
            yield from _views(item)


def test_blueprint_has_a_panel_per_quantity():
    views = list(_views(flight_blueprint().root_container))
    origins = {str(v.origin): type(v).__name__ for v in views}
    for series in paths.ALL_SERIES:
        assert origins[series.origin] == "TimeSeriesView"
    assert origins[paths.WORLD] == "Spatial3DView"
    assert origins[paths.EVENTS] == "TextLogView"
