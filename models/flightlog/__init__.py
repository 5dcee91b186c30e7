"""Flight logs: one format for simulated flights, hardware flights and training data.

A flight is a directory (format described in docs/flightlog.md):

- ``meta.json``: format name and version, flight id, vehicles, formation, controllers, units
  and frames, and the column list of every stream. Written once, atomically.
- ``<stream>.<writer>.csv`` for stream in states, commands, references, timing, events: one
  file per stream and writer, so several processes can log one flight without sharing a file.
  A header row names the columns (units in the names), then one row per sample.

Every row is written and flushed to the operating system as it is appended, so a process
killed mid-flight loses at most the row being written; the reader drops a truncated last line.
The files are plain CSV and JSON: the standard ``csv`` and ``json`` modules read them.

Frames and units: positions and velocities in the world frame W (z up) [m, m/s]; quaternions
``[qx, qy, qz, qw]`` rotating body to world; body rates in the body frame [rad/s]; thrust [N];
times on the flight clock [s].
"""

from models.flightlog.format import (
    FORMAT_NAME,
    FORMAT_VERSION,
    INT_COLUMNS,
    META_FILE,
    STREAM_COLUMNS,
    TEXT_COLUMNS,
    UNITS_AND_FRAMES,
    FlightLogError,
    flight_meta,
)
from models.flightlog.reader import FlightLog, LogEvent, read_flight_log
from models.flightlog.writer import FlightLogWriter

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "INT_COLUMNS",
    "META_FILE",
    "STREAM_COLUMNS",
    "TEXT_COLUMNS",
    "UNITS_AND_FRAMES",
    "FlightLog",
    "FlightLogError",
    "FlightLogWriter",
    "LogEvent",
    "flight_meta",
    "read_flight_log",
]
