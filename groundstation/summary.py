"""Plain-text summaries of flights for the command line."""

from __future__ import annotations


def format_sim_summary(result) -> str:
    """A table of one simulated flight: tracking, separation and timing per vehicle."""
    head = (
        f"{'vehicle':8} {'controller':16} {'rate':>5} {'RMSE m':>8} {'z_max m':>8} "
        f"{'min sep m':>9} {'solve p50/p99 ms':>17} {'late':>6} {'collided':>8}"
    )
    lines = [head, "-" * len(head)]
    for name, v in result.vehicles.items():
        sep = min(v.min_separation_m.values()) if v.min_separation_m else float("nan")
        lines.append(
            f"{name:8} {v.variant:16} {v.rate_hz:5.0f} {v.tracking.rmse_m:8.4f} "
            f"{v.tracking.z_max_m:8.4f} {sep:9.3f} "
            f"{v.timing.median_ms:8.2f}/{v.timing.p99_ms:<8.2f} "
            f"{v.timing.late_ticks:6d} {'yes' if v.collided else 'no':>8}"
        )
    ratio = result.sim_s / result.wall_s if result.wall_s else float("nan")
    lines.append(
        f"simulated {result.sim_s:.1f} s in {result.wall_s:.1f} s wall ({ratio:.1f}x real time)"
    )
    return "\n".join(lines)
