"""Checks of a flight setup against the file system: where its logs, recording and sockets go.

Each failure is one ConfigError (file, key) before any run or socket directory exists: a
logging directory under a file, a recording path that cannot be written, a socket directory
whose socket paths exceed the kernel's limit.
"""

from __future__ import annotations

import os
from pathlib import Path

from groundstation.config.flight import FlightConfig
from models.schema import ConfigError

SOCKET_PATH_MAX = 107
"""Longest path of a unix-domain socket [bytes]: ``sun_path`` holds 108 bytes with its NUL
(Linux unix(7)); ZeroMQ refuses a longer ipc endpoint."""
BUS_SOCKETS = ("pub", "sub", "fake-air-uplink", "fake-air-telemetry")
"""The socket names every run has (groundstation.bus.zmq_bus.address, drivers.radio.plant_wire);
the per-radio ones are ``cmd-<radio>``."""


def socket_names(cfg: FlightConfig) -> list[str]:
    """Every socket name a run of ``cfg`` binds in its socket directory."""
    return [*BUS_SOCKETS, *(f"cmd-{r}" for r in cfg.radios)]


def socket_path_problem(directory: Path, names: list[str]) -> str:
    """Why ``directory`` cannot hold sockets named ``names`` ('' when it can)."""
    longest = max(names, key=len)
    path = os.fsencode(Path(directory) / longest)
    if len(path) > SOCKET_PATH_MAX:
        return (
            f"socket path {os.fsdecode(path)!r} is {len(path)} bytes, over the "
            f"{SOCKET_PATH_MAX}-byte limit of unix sockets: use a shorter directory"
        )
    return ""


def check_paths(cfg: FlightConfig) -> None:
    """Raise the first ConfigError about the setup's directories and files."""
    file = cfg.source
    if cfg.bus.ipc_dir is not None:  # private sockets are ipc whatever the transport
        problem = socket_path_problem(cfg.bus.ipc_dir, socket_names(cfg))
        if problem:
            raise ConfigError(file, "bus.ipc_dir", problem)
    problem = _directory_problem(cfg.logging.directory)
    if problem:
        raise ConfigError(file, "logging.directory", problem)
    rec = cfg.viewer.recording_path
    if rec is not None and cfg.viewer.mode == "save":
        problem = "is a directory" if rec.is_dir() else _directory_problem(rec.parent)
        if problem:
            raise ConfigError(file, "viewer.recording_path", f"{rec}: {problem}")


def _directory_problem(directory: Path) -> str:
    """Why files cannot be made in ``directory`` (created if missing), or ''."""
    existing = Path(directory)
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        return f"{existing} is a file, not a directory"
    if not os.access(existing, os.W_OK | os.X_OK):
        return f"{existing} is not writable"
    return ""
