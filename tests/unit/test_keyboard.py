"""The launcher's stop key: read from its terminal in cbreak mode, restored after; without a
terminal (CI, a pipe) it reads nothing and never fails."""

import os
import pty
import select
import sys
import time

from groundstation.keyboard import StopKey

CHILD = """
import termios, time
from groundstation.keyboard import StopKey
before = termios.tcgetattr(0)
key = StopKey()
print("active" if key.active else "inactive", flush=True)
stops, deadline = 0, time.monotonic() + 10.0
while stops < 2 and time.monotonic() < deadline:
    if key.pressed():
        stops += 1
        print("stop", flush=True)
    time.sleep(0.01)
key.close()
print("restored" if termios.tcgetattr(0) == before else "changed", flush=True)
"""


def read_until(fd, word, timeout_s=10.0):
    out, deadline = b"", time.monotonic() + timeout_s
    while word.encode() not in out and time.monotonic() < deadline:
        if select.select([fd], [], [], 0.1)[0]:
            try:
                out += os.read(fd, 1024)
            except OSError:
                break
    return out.decode(errors="replace")


def test_the_stop_key_is_seen_in_the_launchers_terminal_and_other_keys_are_not():
    pid, fd = pty.fork()  # the child's terminal is the pty, and it is in the foreground
    if pid == 0:
        os.execv(sys.executable, [sys.executable, "-c", CHILD])
    try:
        assert "active" in read_until(fd, "active")
        os.write(fd, b"ab\x1b[A")  # letters and an arrow key: no stop
        time.sleep(0.3)
        os.write(fd, b" ")
        first = read_until(fd, "stop")
        assert "stop" in first and first.count("stop") == 1
        os.write(fd, b"s")
        assert "restored" in read_until(fd, "restored")
    finally:
        os.close(fd)
        os.waitpid(pid, 0)


def test_without_a_terminal_nothing_is_read_and_nothing_fails():
    read, write = os.pipe()
    try:
        key = StopKey(read)
        os.write(write, b" ")
        assert not key.active and not key.pressed()
        key.close()
        assert os.read(read, 1) == b" "  # left for whoever reads stdin
    finally:
        os.close(read)
        os.close(write)
    assert not StopKey().pressed()  # pytest's stdin is no terminal
