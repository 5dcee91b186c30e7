"""Where a recording goes: a .rrd file (the default), a spawned or running viewer, memory.

Every process of a flight that logs opens its stream with the same application id
(``tight-formation``) and the same recording id, so the viewer merges what they log into one
recording. Spawning is refused under pytest or with ``TIGHT_FORMATION_NO_SPAWN`` set: a
``spawn`` request then falls back to saving (if a path is given) or to ``off``.
"""

from __future__ import annotations

import logging
import os
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import rerun as rr
import rerun.blueprint as rrb

from groundstation.viz import paths

Mode = Literal["save", "spawn", "off", "memory"]
MODES: tuple[str, ...] = ("save", "spawn", "off", "memory")
NO_SPAWN_ENV = "TIGHT_FORMATION_NO_SPAWN"

log = logging.getLogger(__name__)


class SinkError(ValueError):
    """A recording sink cannot be opened as asked (unknown mode, missing path)."""


@dataclass(frozen=True)
class Sink:
    """An open recording stream and where it goes.

    ``mode`` is the effective mode (a refused spawn shows as save or off), ``path`` the .rrd
    being written (or None), ``memory`` the in-memory recording of mode ``memory``.
    """

    stream: rr.RecordingStream
    mode: Mode
    path: Path | None = None
    url: str | None = None
    memory: rr.MemoryRecording | None = None


def new_recording_id() -> str:
    """A fresh recording id for a flight; hand the same id to every process that logs it."""
    return f"flight-{uuid.uuid4().hex[:12]}"


def spawn_allowed() -> bool:
    """False under pytest or when TIGHT_FORMATION_NO_SPAWN is set (to anything but empty)."""
    return not (os.environ.get("PYTEST_CURRENT_TEST") or os.environ.get(NO_SPAWN_ENV))


def open_recording(
    recording_id: str,
    mode: Mode = "save",
    path: str | Path | None = None,
    url: str | None = None,
    blueprint: rrb.Blueprint | None = None,
) -> Sink:
    """Open a recording stream of the flight ``recording_id``.

    - ``save``: write ``path`` (.rrd, required); with ``url`` also stream to that viewer.
    - ``spawn``: start a viewer and stream to it (with ``url``: connect to that running
      viewer instead, ``rr.connect_grpc``); with ``path`` also save.
    - ``memory``: keep the recording in memory (``Sink.memory``); tests.
    - ``off``: a disabled stream; every log call is a no-op.

    ``url`` is a rerun gRPC address, e.g. ``rerun+http://127.0.0.1:9876/proxy``.
    """
    if mode not in MODES:
        raise SinkError(f"viewer mode {mode!r}; must be one of {', '.join(MODES)}")
    file = Path(path) if path is not None else None
    if mode == "spawn" and url is None and not spawn_allowed():
        fallback: Mode = "save" if file is not None else "off"
        log.warning(
            "viewer spawn refused (pytest or %s set); mode %s instead", NO_SPAWN_ENV, fallback
        )
        mode = fallback
    if mode == "save" and file is None:
        raise SinkError("viewer mode 'save' needs a recording path")
    stream = rr.RecordingStream(
        paths.APPLICATION_ID, recording_id=recording_id, default_enabled=mode != "off"
    )
    if mode == "off":
        return Sink(stream, "off")
    if mode == "memory":
        memory = stream.memory_recording()
        if blueprint is not None:
            stream.send_blueprint(blueprint)
        return Sink(stream, "memory", memory=memory)
    if file is not None:
        file.parent.mkdir(parents=True, exist_ok=True)
    sinks: list = [rr.FileSink(str(file))] if file is not None else []
    if url is not None:
        sinks.append(rr.GrpcSink(url))
    elif mode == "spawn":
        rr.spawn(connect=False, recording=stream)
        sinks.append(rr.GrpcSink())
    rr.set_sinks(*sinks, default_blueprint=blueprint, recording=stream)
    return Sink(stream, mode, path=file, url=url)
