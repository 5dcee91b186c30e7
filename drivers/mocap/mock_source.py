"""The mock source: frames the mock plant process publishes (with its sensor model's noise,
latency and occlusions), presented as libmotioncapture would present them.

Like the libmotioncapture source (drivers.mocap.motioncapture_source), ``wait_for_next_frame``
hands over the newest frame queued and counts the older ones it skipped: a mocap process that
fell behind publishes one current state, not its backlog at once."""

from __future__ import annotations

from drivers.mocap.base import body_from_xyzw


class MockMocapSource:
    """Reads the plant's frames from ``frames``: a latest-value subscriber the mocap process
    opens on the bus (``recv(timeout_ms)`` -> the newest valid frame with ``t_s``, ``bodies``,
    ``positions_m`` (3 per body) and ``quaternions_xyzw`` (4 per body), or None; ``counts``
    with ``received`` and ``dropped``; ``socket``), so that the drivers need nothing of the
    ground station's bus."""

    def __init__(self, frames) -> None:
        if frames is None:
            raise ValueError("the mock mocap source needs the plant's frames (EdgeContext.frames)")
        self.subscriber = frames
        self.rigid_bodies: dict = {}
        self.frame_time_s = float("nan")
        self.frames_total = 0
        self.skipped = 0

    def wait_for_next_frame(self, timeout_s: float) -> bool:
        counts = self.subscriber.counts
        before = counts.received - counts.dropped
        msg = self.subscriber.recv(timeout_ms=timeout_s * 1000.0)
        if msg is None:
            return False
        frames = max(counts.received - counts.dropped - before, 1)
        self.frames_total += frames
        self.skipped += frames - 1
        self.rigid_bodies = {
            name: body_from_xyzw(
                name, msg.positions_m[3 * i : 3 * i + 3], msg.quaternions_xyzw[4 * i : 4 * i + 4]
            )
            for i, name in enumerate(msg.bodies)
        }
        self.frame_time_s = msg.t_s
        return True

    def close(self) -> None:
        self.subscriber.socket.close(linger=0)
