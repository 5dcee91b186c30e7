"""Is the active process hung, or only starved? The rule its hot standby applies (pure).

A hung process (SIGSTOP, a deadlock, a main thread blocked on a dead device) keeps its lock,
so its standby, blocked on that lock, would wait for ever while the vehicles fly on stale
states. Its sign of life, a time stamp its main loop writes every pass
(groundstation.processes.liveness), stops; but so does a starved one's on a machine whose
cores are full, and killing a starved process would turn a slow flight into a takeover. The
two differ in what the kernel says of the main thread: a starved thread is runnable (state
``R``: it waits for a core) and gets some CPU time over a few scheduler periods (CFS gives a
nice-19 thread about 1.5 % of a core next to nice-0 work, 2 ms in 0.15 s); a stopped or
blocked one is not runnable and gets none.

So the active process is **hung** when its stamp is older than ``hang_s``, its main thread
has used less than ``CPU_EPS_NS`` of CPU time over the last ``quiet_s`` of that, and it was
not runnable at the last look. What is not caught: a main loop that spins without passing
its stamp (it uses CPU), and a deadlocked thread beside a main loop that still runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

HANG_S = 0.3
"""Stamp age after which a quiet process is hung [s]. A link guard flies a vehicle blind for its
``blind_window_s`` (0.6 s) after its states stop (groundstation.loop.link_guard); the standby's
takeover adds 25-70 ms (docs/runtime.md), so 0.3 s leaves the states back within the
window, and a mocap stopped for 0.2 s (the fault matrix's short dropout) is not killed."""
QUIET_S = 0.15
"""The stretch at the end of ``HANG_S`` over which the main thread must use no CPU [s]."""
CPU_EPS_NS = 200_000
"""CPU time a hung main thread may still show over ``QUIET_S`` [ns]: accounting noise, far
below the 2 ms a starved nice-19 thread gets (module docstring)."""


@dataclass(frozen=True)
class HangWatch:
    """What the standby saw of the active process's main thread: its CPU time [ns] when the
    current quiet stretch began, and when that was [s, CLOCK_MONOTONIC]."""

    cpu_ns: int | None = None
    quiet_since_s: float = math.inf


def watch(
    w: HangWatch,
    now_s: float,
    stamp_age_s: float,
    cpu_ns: int | None,
    runnable: bool,
    hang_s: float = HANG_S,
    quiet_s: float = QUIET_S,
) -> tuple[HangWatch, bool]:
    """One look: ``stamp_age_s`` [s] since the active process's last pass (inf: not armed),
    its main thread's CPU time ``cpu_ns`` [ns] (None: unreadable, e.g. already gone) and
    whether that thread is ``runnable``. Returns the new watch and whether it is hung."""
    if not math.isfinite(stamp_age_s) or stamp_age_s < hang_s - quiet_s or cpu_ns is None:
        return HangWatch(), False
    if runnable or w.cpu_ns is None or cpu_ns - w.cpu_ns > CPU_EPS_NS:
        return HangWatch(cpu_ns, now_s), False
    hung = stamp_age_s >= hang_s and now_s - w.quiet_since_s >= quiet_s
    return w, hung
