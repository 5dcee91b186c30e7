"""A standby's hang rule (groundstation.safety.hang) and what it reads of a real process
(groundstation.processes.liveness): a stopped process is hung, a starved or busy one never."""

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from groundstation.processes.liveness import ActiveStamp, Stamp, main_thread
from groundstation.safety.hang import CPU_EPS_NS, HANG_S, HangWatch, watch

DT = 0.05  # a standby's look period [s]


def looks(ages, cpus, runnable=False):
    """Feed the rule one look per DT; the look index at which it says hung (None: never)."""
    w = HangWatch()
    for k, (age, cpu) in enumerate(zip(ages, cpus, strict=True)):
        w, hung = watch(w, k * DT, age, cpu, runnable)
        if hung:
            return k
    return None


def test_a_stopped_process_is_hung_once_its_stamp_is_hang_s_old():
    ages = [k * DT for k in range(40)]
    k = looks(ages, [10**9] * 40)
    assert k is not None and HANG_S <= ages[k] <= HANG_S + 2 * DT, ages[k] if k else k


def test_a_short_stop_or_a_stamp_never_armed_is_not_a_hang():
    assert looks([k * DT for k in range(5)], [10**9] * 5) is None  # 0.2 s
    assert looks([math.inf] * 40, [10**9] * 40) is None


def test_a_starved_or_running_process_is_never_hung():
    ages = [k * DT for k in range(100)]  # silent for 5 s
    assert looks(ages, [10**9] * 100, runnable=True) is None  # waits for a core
    assert looks(ages, [10**9 + k * 3 * CPU_EPS_NS for k in range(100)]) is None  # gets some
    assert looks(ages, [None] * 100) is None  # gone, or not this standby's sibling


def test_cpu_time_restarts_the_quiet_stretch():
    ages = [k * DT for k in range(40)]
    assert looks(ages, [10**9] * 40) == 6  # quiet from the look at 0.15 s on
    cpus = [10**9 if k < 5 else 10**9 + 10 * CPU_EPS_NS for k in range(40)]  # ran at 0.25 s
    assert looks(ages, cpus) == 8


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_kernel_tells_a_stopped_process_from_a_busy_one(tmp_path):
    """A real child that passes its stamp in a loop: SIGSTOP makes it hung within about
    HANG_S; a child that spins without passing its stamp (what a starved process looks like
    to the rule: it still gets CPU) is never hung."""
    path = tmp_path / "x.alive"
    loop = textwrap.dedent(f"""
        import sys, time
        from groundstation.processes.liveness import ActiveStamp
        s = ActiveStamp({str(path)!r})
        s.touch()
        busy = sys.argv[1] == "busy"
        while True:
            if not busy:
                s.touch()
                time.sleep(0.005)
    """)
    stamp = Stamp(path)

    def watch_child(mode, stop):
        child = subprocess.Popen([sys.executable, "-c", loop, mode], cwd=os.getcwd())
        try:
            deadline = time.monotonic() + 20.0
            while stamp.read() == (0, 0.0) or stamp.read()[0] != child.pid:
                assert time.monotonic() < deadline, "the child never passed its stamp"
                time.sleep(0.01)
            if stop:
                child.send_signal(signal.SIGSTOP)
            w, t0 = HangWatch(), time.monotonic()
            while time.monotonic() - t0 < 1.5:
                pid, t_s = stamp.read()
                now = time.monotonic()
                cpu, runnable, parent = main_thread(pid)
                assert parent == os.getpid()
                w, hung = watch(w, now, now - t_s, cpu, runnable)
                if hung:
                    return now - t0
                time.sleep(DT)
            return None
        finally:
            child.kill()
            child.wait()

    took = watch_child("loop", stop=True)
    assert took is not None and took < HANG_S + 0.5, took
    assert watch_child("busy", stop=False) is None


def test_a_closed_stamp_is_disarmed(tmp_path):
    active = ActiveStamp(tmp_path / "y.alive")
    active.touch()
    assert Stamp(tmp_path / "y.alive").read()[1] > 0.0
    active.close()
    active.touch()  # after the loop ended: no effect
    assert Stamp(tmp_path / "y.alive").read() == (os.getpid(), 0.0)
