"""The long flight's memory figures (tools.bench_runtime.memory_figures)."""

import math

from tools.bench_runtime import memory_figures


def test_a_sample_taken_while_the_processes_stop_does_not_erase_the_figures():
    samples = [
        (0.0, {"bus": 50.0, "ctl": 160.0}),
        (30.0, {"bus": 50.5, "ctl": 161.0}),
        (60.0, {"bus": 51.0, "ctl": math.nan}),  # ctl gone between listing and reading
        (61.0, {}),  # the launcher had stopped its children
    ]
    fig = memory_figures(samples)
    assert fig["rss_growth_mib"] == {"bus": 1.0, "ctl": 1.0}
    assert fig["rss_mib"] == {"bus": 51.0, "ctl": 161.0}
    assert fig["rss_window_s"] == 60.0
    assert fig["rss_peak_mib"] == {"bus": 51.0, "ctl": 161.0}
    assert memory_figures([(0.0, {"bus": 50.0})]) == {}
