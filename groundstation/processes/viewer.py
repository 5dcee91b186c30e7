"""The viewer process: every stream of the bus (but the mock's setpoints and frames) into
one rerun recording, through groundstation.viz's throttled view and socket-free loop.

The recording goes where ``[viewer]`` says: ``save`` writes ``recording_path`` or
``<run dir>/flight.rrd``; ``spawn`` opens a viewer. The recording id is the run directory's
name, so other processes could log into the same recording.
"""

from __future__ import annotations

from groundstation.bus import topics
from groundstation.processes.common import ProcessContext, main_of
from groundstation.viz import FlightView
from groundstation.viz.runner import run_viewer
from groundstation.viz.throttle import ThrottledView

STREAMS = (
    "state", "command", "reference", "diag", "timing", "link", "verdict", "phase",
    "heartbeat", "event",
)  # fmt: skip
RECORDING_FILE = "flight.rrd"


def recording_path(config, run_dir):
    """Where the viewer saves the recording of a run."""
    return config.viewer.recording_path or run_dir / RECORDING_FILE


def main(ctx: ProcessContext) -> None:
    cfg = ctx.config
    sub = ctx.bus.subscriber(*(topics.stream_prefix(s) for s in STREAMS))
    view = FlightView.from_config(
        cfg, ctx.args.run_dir.name, path=recording_path(cfg, ctx.args.run_dir)
    )
    throttled = ThrottledView(view, rate_hz=cfg.viewer.rate_hz)
    ctx.ready()

    def next_message():
        ctx.heartbeat()
        return sub.recv(timeout_ms=5)

    try:
        run_viewer(next_message, throttled, ctx.clock.now, stop=lambda: not ctx.running)
    finally:
        throttled.close()


if __name__ == "__main__":
    main_of("viewer", main)
