"""The viewer process: every stream of the bus (but the mock's setpoints and frames) into
one rerun recording, through groundstation.viz's throttled view and socket-free loop.

Decimated at the source: the latest-value streams (states at the mocap rate, references and
controller diagnostics) come through one latest-value subscriber per topic, read once per
viewer frame (``viewer.rate_hz``), so the viewer decodes only what it draws; the streams
where every message counts (events, verdicts, phases, heartbeats, timing, link health) are
drained in full each frame.

The recording goes where ``[viewer]`` says: ``save`` writes ``recording_path`` or
``<run dir>/flight.rrd``; ``spawn`` opens a viewer. The recording id is the run directory's
name, so other processes could log into the same recording.
"""

from __future__ import annotations

from collections import deque

from groundstation.bus import topics
from groundstation.processes.common import ProcessContext, main_of
from groundstation.viz import FlightView
from groundstation.viz.runner import run_viewer
from groundstation.viz.throttle import ThrottledView

LATEST = ("state", "reference", "diag")
EVERY = ("command", "timing", "link", "verdict", "phase", "heartbeat", "event")
RECORDING_FILE = "flight.rrd"


def recording_path(config, run_dir):
    """Where the viewer saves the recording of a run."""
    return config.viewer.recording_path or run_dir / RECORDING_FILE


def main(ctx: ProcessContext) -> None:
    cfg = ctx.config
    latest = [ctx.bus.subscriber(topics.exact(s, v), latest=True)
              for s in LATEST for v in cfg.vehicle_names]  # fmt: skip
    every = ctx.bus.subscriber(*(topics.stream_prefix(s) for s in EVERY))
    view = FlightView.from_config(
        cfg, ctx.args.run_dir.name, path=recording_path(cfg, ctx.args.run_dir)
    )
    throttled = ThrottledView(view, rate_hz=cfg.viewer.rate_hz)
    ctx.ready()

    frame_s = 1.0 / cfg.viewer.rate_hz
    queue: deque = deque()
    next_frame = [ctx.clock.now()]

    def next_message():
        ctx.heartbeat()
        if not queue:
            ctx.clock.sleep_until(next_frame[0])
            next_frame[0] = max(next_frame[0] + frame_s, ctx.clock.now())
            queue.extend(m for m in (sub.recv() for sub in latest) if m is not None)
            queue.extend(every.drain())
        return queue.popleft() if queue else None

    try:
        run_viewer(next_message, throttled, ctx.clock.now, stop=lambda: not ctx.running)
    finally:
        throttled.close()


if __name__ == "__main__":
    main_of("viewer", main)
