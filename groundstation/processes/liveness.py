"""The active process's sign of life, and what the kernel says of its main thread: what a hot
standby reads to tell a hung active process from a starved one (groundstation.safety.hang).

The stamp is 16 bytes in ``<socket dir>/<name>.alive``, shared through ``mmap`` so that the
active process's main loop writes it on every pass without a system call: the pid of the
process holding the lock and the ``time.monotonic()`` of the loop's last pass [s] (the
system-wide CLOCK_MONOTONIC, the same in every process; 0 while not armed: before the loop
runs, after it ended). Linux ``/proc`` gives the main thread's CPU time
(``/proc/<pid>/schedstat``, nanoseconds, the leader thread only) and its scheduler state.
"""

from __future__ import annotations

import mmap
import os
import struct
import time
from pathlib import Path

STAMP = struct.Struct("<qd")  # pid, monotonic time of the last pass [s] (0: not armed)


class Stamp:
    """The shared stamp file, opened (and created zeroed) by the active process and its
    standby alike."""

    def __init__(self, path: Path) -> None:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            if os.fstat(fd).st_size < STAMP.size:
                os.ftruncate(fd, STAMP.size)
            self._map = mmap.mmap(fd, STAMP.size)
        finally:
            os.close(fd)

    def write(self, pid: int, t_s: float) -> None:
        STAMP.pack_into(self._map, 0, pid, t_s)

    def read(self) -> tuple[int, float]:
        """(pid, monotonic time of the last pass [s]; 0.0: not armed)."""
        pid, t_s = STAMP.unpack_from(self._map, 0)
        return int(pid), float(t_s)

    def close(self) -> None:
        self._map.close()


class ActiveStamp:
    """The lock holder's side: armed by its first :meth:`touch` (its loop runs), disarmed on
    :meth:`close` (the loop ended), so a long start or an orderly stop is never read as a hang."""

    def __init__(self, path: Path) -> None:
        self._stamp = Stamp(path)
        self._pid = os.getpid()
        self._stamp.write(self._pid, 0.0)
        self.closed = False

    def touch(self) -> None:
        if not self.closed:
            self._stamp.write(self._pid, time.monotonic())

    def close(self) -> None:
        if not self.closed:
            self._stamp.write(self._pid, 0.0)
            self._stamp.close()
            self.closed = True


def main_thread(pid: int) -> tuple[int | None, bool, int | None]:
    """(CPU time of ``pid``'s main thread [ns], whether it is runnable (state ``R``), its
    parent's pid); (None, False, None) when the process is gone or /proc is unreadable."""
    try:
        cpu_ns = int(Path(f"/proc/{pid}/schedstat").read_text().split()[0])
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return cpu_ns, fields[0] == "R", int(fields[1])
    except (OSError, ValueError, IndexError):
        return None, False, None
