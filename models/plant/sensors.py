"""Motion capture as the ground station sees it (pure model).

:class:`MocapSensor` takes frames at ``rate_hz`` (frame k at t = k / rate_hz) of every body:
position with Gaussian noise (m, per axis), attitude with a Gaussian rotation-vector error
(rad, per axis, body frame), each body missing from a frame with the dropout (occlusion)
probability, like libmotioncapture's ``rigidBodies``; a ``misaligned`` body's attitude is
turned 90 deg about its own z (a rigid body defined with the wrong forward). A frame becomes
available to the ground station ``latency_s`` after its measurement time. Velocity is not
measured: the ground station differentiates positions (groundstation.loop.estimator, the one
estimator of the mocap process and the simulator).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from models.plant.settings import MocapSettings
from models.rotation import quat_from_rotvec_np, quat_multiply_np
from models.state import POS, QUAT

_QUARTER_TURN_Z = np.array([0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)])
"""A body frame turned +90 deg about its z axis (xyzw): x along the vehicle's left."""


@dataclass(frozen=True)
class MocapBody:
    """One rigid body of a frame: world position [m], attitude xyzw (body to world)."""

    name: str
    position_m: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float]


@dataclass(frozen=True)
class MocapFrame:
    """Frame ``seq`` measured at ``t_s``, available to the ground station at ``available_s``.

    ``bodies`` holds the visible bodies only (an occluded body is missing).
    """

    seq: int
    t_s: float
    available_s: float
    bodies: tuple[MocapBody, ...]

    def body(self, name: str) -> MocapBody | None:
        """The body called ``name``, or None when it was occluded."""
        return next((b for b in self.bodies if b.name == name), None)


@dataclass(frozen=True)
class MocapState:
    """The next frame number, frames measured but not yet available, the generator state."""

    next_seq: int
    pending: tuple[MocapFrame, ...]
    rng: dict


class MocapSensor:
    """Frames of the bodies ``names`` (in the order of the true-state rows given to capture)."""

    def __init__(
        self,
        settings: MocapSettings,
        names: Sequence[str],
        seed: int = 0,
        misaligned: Sequence[str] | None = None,
    ) -> None:
        """``misaligned``: the bodies of ``names`` defined 90 deg off the vehicle's forward
        (default: ``settings.misaligned``, for ``names`` that are vehicle names)."""
        self.settings = settings
        self.names = tuple(names)
        self.seed = seed
        turned = set(settings.misaligned if misaligned is None else misaligned)
        unknown = turned - set(self.names)
        if unknown:
            raise ValueError(f"misaligned bodies {sorted(unknown)} are not among {self.names}")
        self._turn = np.array([n in turned for n in self.names])
        self._rng = np.random.Generator(np.random.PCG64(0))

    def initial_state(self) -> MocapState:
        rng = np.random.Generator(np.random.PCG64([self.seed, 0x6D6F636170]))
        return MocapState(next_seq=0, pending=(), rng=rng.bit_generator.state)

    def next_capture_s(self, state: MocapState) -> float:
        """Measurement time of the next frame [s]."""
        return state.next_seq / self.settings.rate_hz

    def capture(self, state: MocapState, t_s: float, true_states: np.ndarray) -> MocapState:
        """Measure every frame due by t_s from ``true_states`` (N, 13), the truth at t_s.

        Step the plant to :meth:`next_capture_s` before calling, so the truth is the state at
        the frame's time (to within a physics step).
        """
        rate, s = self.settings.rate_hz, self.settings
        truth = np.asarray(true_states, dtype=float)
        if truth.shape != (len(self.names), 13):
            raise ValueError(f"true_states must be ({len(self.names)}, 13), got {truth.shape}")
        rng = self._rng  # scratch generator: its state comes from, and goes back to, state
        rng.bit_generator.state = state.rng
        frames, seq = list(state.pending), state.next_seq
        while seq / rate <= t_s + 1e-9:
            n = len(self.names)
            pos = truth[:, POS] + s.position_noise_m * rng.standard_normal((n, 3))
            error = quat_from_rotvec_np(s.attitude_noise_rad * rng.standard_normal((n, 3)))
            quat = quat_multiply_np(truth[:, QUAT], error)
            if self._turn.any():
                quat[self._turn] = quat_multiply_np(quat[self._turn], _QUARTER_TURN_Z)
            seen = rng.random(n) >= s.dropout_probability
            bodies = tuple(
                MocapBody(name, tuple(pos[i].tolist()), tuple(quat[i].tolist()))
                for i, name in enumerate(self.names)
                if seen[i]
            )
            t_frame = seq / rate
            frames.append(MocapFrame(seq, t_frame, t_frame + s.latency_s, bodies))
            seq += 1
        return MocapState(next_seq=seq, pending=tuple(frames), rng=rng.bit_generator.state)

    def due(self, state: MocapState, t_now: float) -> tuple[MocapState, list[MocapFrame]]:
        """Frames available by ``t_now`` (oldest first), removed from the pending ones."""
        ready = [f for f in state.pending if f.available_s <= t_now + 1e-12]
        if not ready:
            return state, []
        rest = tuple(f for f in state.pending if f.available_s > t_now + 1e-12)
        return replace(state, pending=rest), ready
