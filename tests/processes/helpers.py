"""Reading the plant truth of a flight's log for the process tests (models.flightlog.outcome
on a report's run directory)."""

from models.flightlog import outcome


def truth(report):
    """Plant truth per vehicle: (times, positions (n, 3))."""
    return {v: (t, x[:, :3]) for v, (t, x) in outcome.truth(report.run_dir).items()}


def final_heights(report) -> dict[str, float]:
    return outcome.final_heights(outcome.truth(report.run_dir))


def highest_after(report, t_s: float) -> dict[str, float]:
    return outcome.highest_after(outcome.truth(report.run_dir), t_s)


def closest_approach(report, after_s: float = 0.0) -> float:
    """The smallest distance between two vehicle centres [m] in the plant truth after
    ``after_s`` (the plant's own collision event fires only under 0.05 m)."""
    return outcome.closest_approach(outcome.truth(report.run_dir), after_s)


def worst_impact_speed(report) -> float:
    """The largest downward speed [m/s] within 3 cm of the floor (plant truth)."""
    return outcome.worst_impact_speed(outcome.truth(report.run_dir))
