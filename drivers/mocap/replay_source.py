"""Replays the mocap states of a flight log as frames, at their recorded pace.

Every distinct time stamp of the log's ``mocap`` states is one frame; its bodies are the
vehicles with a state at that time, named by ``bodies`` (vehicle -> rigid-body name). Frame
times are shifted so the first frame plays ``start_delay_s`` after the source is created.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from drivers.mocap.base import body_from_xyzw
from models.flightlog import read_flight_log
from models.state import POS, QUAT


class ReplayMocapSource:
    def __init__(
        self,
        log_dir: str | Path,
        bodies: Mapping[str, str],
        clock: Callable[[], float],
        sleep_until: Callable[[float], None],
        start_delay_s: float = 0.0,
        source: str = "mocap",
    ) -> None:
        log = read_flight_log(log_dir)
        rows = []
        for vehicle, body in bodies.items():
            if source not in log.sources(vehicle):
                continue
            times, states = log.states(vehicle, source)
            rows += [(float(t), body, x) for t, x in zip(times, states, strict=True)]
        rows.sort(key=lambda r: r[0])
        self._frames: list[tuple[float, dict]] = []
        for t, body, x in rows:
            if not self._frames or self._frames[-1][0] != t:
                self._frames.append((t, {}))
            self._frames[-1][1][body] = body_from_xyzw(body, x[POS], x[QUAT])
        self.clock, self.sleep_until = clock, sleep_until
        first = self._frames[0][0] if self._frames else 0.0
        self.offset_s = clock() + start_delay_s - first
        self._next = 0
        self.rigid_bodies: dict = {}
        self.frame_time_s = float("nan")

    @property
    def frames(self) -> int:
        return len(self._frames)

    @property
    def finished(self) -> bool:
        return self._next >= len(self._frames)

    def wait_for_next_frame(self, timeout_s: float) -> bool:
        if self.finished:
            self.sleep_until(self.clock() + timeout_s)
            return False
        t_log, bodies = self._frames[self._next]
        due = t_log + self.offset_s
        if due > self.clock() + timeout_s:
            self.sleep_until(self.clock() + timeout_s)
            return False
        self.sleep_until(due)
        self._next += 1
        self.rigid_bodies = dict(bodies)
        self.frame_time_s = due
        return True

    def close(self) -> None:
        self._frames = []
