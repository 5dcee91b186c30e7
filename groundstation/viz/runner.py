"""The viewer process's loop, free of sockets: messages in, a ThrottledView out.

The bus side wraps it: it passes a callable that returns the next decoded message (or None
after waiting briefly for one), a stop flag, and the process's monotonic clock.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from groundstation.viz.throttle import ThrottleCounts, ThrottledView

MessageSource = Iterable[Any] | Callable[[], Any]


def run_viewer(
    source: MessageSource,
    view: ThrottledView,
    clock: Callable[[], float],
    *,
    stop: Callable[[], bool] | None = None,
) -> ThrottleCounts:
    """Offer every message of ``source`` to ``view`` and flush it as ``clock`` [s] advances.

    ``source`` is an iterable of messages (the loop ends when it is exhausted) or a callable
    returning the next message, or None when none arrived: it should wait up to a few
    milliseconds for one (e.g. a zmq poll with a timeout) so that the loop does not spin. A
    callable ends the loop by raising StopIteration. ``stop()`` is checked before every
    message; true ends the loop. Items may be :mod:`groundstation.messages` messages or
    :class:`~groundstation.viz.throttle.ControllerDiagnostics`; anything else is counted as
    ignored. The loop ends with a forced flush; the caller closes the view.
    """
    pull = source if callable(source) else iter(source).__next__
    while stop is None or not stop():
        try:
            msg = pull()
        except StopIteration:
            break
        if msg is not None:
            view.offer(msg)
        now = clock()
        if view.due(now):
            view.flush(now)
    view.flush(clock(), force=True)
    return view.counts
