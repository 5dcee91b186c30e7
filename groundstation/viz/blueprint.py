"""The viewer layout: the 3D scene and the event log on the left, one time-series panel per
quantity (one series per vehicle) on the right, all on the flight_time timeline."""

from __future__ import annotations

import rerun.blueprint as rrb

from groundstation.viz import paths


def flight_blueprint(columns: int = 3) -> rrb.Blueprint:
    """Blueprint of a flight recording (works for live, saved and replayed recordings)."""
    panels = [
        rrb.TimeSeriesView(origin=s.origin, name=s.title, plot_legend=rrb.PlotLegend(visible=True))
        for s in paths.ALL_SERIES
    ]
    scene = rrb.Vertical(
        rrb.Spatial3DView(origin=paths.WORLD, name="formation"),
        rrb.TextLogView(origin=paths.EVENTS, name="events"),
        row_shares=[3, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(scene, rrb.Grid(*panels, grid_columns=columns), column_shares=[2, 3]),
        rrb.TimePanel(timeline=paths.TIMELINE),
        collapse_panels=True,
    )
