"""The live rerun view, recordings and replay: the only package that imports rerun.

- :class:`FlightView` logs messages and arrays into one recording (``view.py``).
- :class:`ThrottledView` keeps the latest of each stream and logs at a bounded rate
  (``throttle.py``): what a viewer process feeds from the bus.
- :func:`run_viewer` is the socket-free loop of the viewer process (``runner.py``).
- :func:`replay_to_rrd` turns a flight log into a recording (``replay.py``).
- :func:`open_recording` chooses the sink: .rrd file, spawned or running viewer, memory.

docs/viewer.md describes the layout, the API and the costs.
"""

from groundstation.viz.blueprint import flight_blueprint
from groundstation.viz.scene import SceneSpec
from groundstation.viz.sinks import Sink, SinkError, new_recording_id, open_recording
from groundstation.viz.view import FlightView

__all__ = [
    "FlightView",
    "SceneSpec",
    "Sink",
    "SinkError",
    "flight_blueprint",
    "new_recording_id",
    "open_recording",
]
