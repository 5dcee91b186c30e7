"""The launcher's emergency-stop key: one key press in its terminal stops every vehicle.

:class:`StopKey` puts the terminal in cbreak mode (keys arrive one at a time, unechoed; Ctrl-C
still raises SIGINT) and restores it on :meth:`close`. It reads only a terminal the launcher
runs in the foreground of: with stdin a pipe or a file (CI, tests) or the launcher in the
background (changing the terminal would stop it with SIGTTOU), it reads nothing and never
fails. The key is the space bar or ``s``, single bytes no other key sends (arrow and
function keys start with ESC).
"""

from __future__ import annotations

import contextlib
import os
import select
import sys
import termios
import tty

STOP_KEYS = frozenset(b" sS")
KEY_HELP = "press the space bar (or s) to stop every vehicle at once; Ctrl-C lands"


class StopKey:
    """Watches one terminal for the stop key (``pressed``); inactive without a terminal."""

    def __init__(self, fd: int | None = None) -> None:
        self.fd = _foreground_terminal(fd)
        self._saved = None
        if self.fd is not None:
            self._saved = termios.tcgetattr(self.fd)
            tty.setcbreak(self.fd, termios.TCSANOW)

    @property
    def active(self) -> bool:
        return self.fd is not None

    def pressed(self) -> bool:
        """True when the stop key was pressed since the last call (other keys are read and
        ignored); never blocks."""
        if self.fd is None:
            return False
        hit = False
        while select.select([self.fd], [], [], 0.0)[0]:
            try:
                data = os.read(self.fd, 64)
            except OSError:
                return hit
            if not data:  # the terminal closed
                return hit
            hit = hit or any(b in STOP_KEYS for b in data)
        return hit

    def close(self) -> None:
        """Give the terminal its settings back."""
        if self.fd is not None and self._saved is not None:
            with contextlib.suppress(termios.error):
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
        self.fd = None


def _foreground_terminal(fd: int | None) -> int | None:
    """``fd`` (default: stdin's) when it is a terminal this process group owns, else None."""
    try:
        if fd is None:
            fd = sys.stdin.fileno()
        if not os.isatty(fd) or os.tcgetpgrp(fd) != os.getpgrp():
            return None
    except (AttributeError, OSError, ValueError):  # no stdin, or one without a descriptor
        return None
    return fd
