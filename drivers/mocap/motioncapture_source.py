"""A real motion-capture system through libmotioncapture (PyPI ``motioncapture``).

``motioncapture.connect`` to an absent server blocks forever (FACTS.md 6), so it runs in a
daemon thread and :class:`MotionCaptureSource` gives up after ``connect_timeout_s``; a reader
thread then waits for frames and hands the newest one over. Frames carry no usable capture
time, so ``frame_time_s`` is the flight time the frame was received.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from drivers.mocap.base import MocapError, Quaternion, RigidBody


def _copy(bodies) -> dict[str, RigidBody]:
    out = {}
    for name, body in bodies.items():
        r = body.rotation
        out[name] = RigidBody(
            name, np.array(body.position, dtype=float), Quaternion(r.w, r.x, r.y, r.z)
        )
    return out


class MotionCaptureSource:
    """``kind``: vicon, optitrack, qualisys, vrpn (or mock: frames without bodies)."""

    def __init__(
        self,
        kind: str,
        hostname: str,
        clock: Callable[[], float],
        connect_timeout_s: float = 5.0,
        connect: Callable | None = None,
    ) -> None:
        if connect is None:
            import motioncapture

            connect = motioncapture.connect
        self.clock = clock
        self.rigid_bodies: dict = {}
        self.frame_time_s = float("nan")
        self._new = threading.Condition()
        self._latest: tuple[float, dict] | None = None
        self._error: BaseException | None = None
        self._closed = False
        found: list = []

        def open_it() -> None:
            try:
                found.append(connect(kind, {"hostname": hostname}))
            except BaseException as exc:  # reported below
                found.append(exc)

        opener = threading.Thread(target=open_it, name="mocap-connect", daemon=True)
        opener.start()
        opener.join(connect_timeout_s)
        if not found:
            raise MocapError(f"{kind} at {hostname!r}: no connection after {connect_timeout_s} s")
        if isinstance(found[0], BaseException):
            raise MocapError(f"{kind} at {hostname!r}: {found[0]}")
        self._mc = found[0]
        threading.Thread(target=self._read, name="mocap-reader", daemon=True).start()

    def _read(self) -> None:
        try:
            while not self._closed:
                self._mc.waitForNextFrame()
                frame = (self.clock(), _copy(self._mc.rigidBodies))
                with self._new:
                    self._latest = frame
                    self._new.notify_all()
        except BaseException as exc:  # surfaced by wait_for_next_frame
            with self._new:
                self._error = exc
                self._new.notify_all()

    def wait_for_next_frame(self, timeout_s: float) -> bool:
        with self._new:
            if self._latest is None and self._error is None:
                self._new.wait(timeout_s)
            if self._error is not None:
                raise MocapError(f"motion capture failed: {self._error}")
            if self._latest is None:
                return False
            self.frame_time_s, self.rigid_bodies = self._latest
            self._latest = None
            return True

    def close(self) -> None:
        self._closed = True
