"""What a controller or link process knows of the team from the bus: the newest valid state
of every vehicle, the newest verdict and flight phase.

Each read polls every subscriber once and decodes only the newest frame of each topic that
has something new (``Subscriber.newest``: a malformed newest frame never hides the good one
before it). A state stamped more than FUTURE_TOLERANCE_S ahead of this process's clock is
refused, never latched.
"""

from __future__ import annotations

import math

import numpy as np

from groundstation.bus import topics
from groundstation.bus.subscriber import Readable
from groundstation.loop.radio_loop import PhaseView
from groundstation.loop.vehicle_loop import Observation
from groundstation.messages import FlightPhase, VehicleState, Verdict

FUTURE_TOLERANCE_S = 0.05
PHASE_STALE_S = 1.0


def observation(msg: VehicleState) -> Observation:
    """The loops' view of a VehicleState: (t_s, [p, v, q xyzw])."""
    return Observation(msg.t_s, np.array((*msg.position_m, *msg.velocity_m_s,
                                          *msg.quaternion_xyzw)))  # fmt: skip


class TeamView:
    """The team as one process sees it (``bus``: its groundstation.bus Bus)."""

    def __init__(self, bus, vehicles) -> None:
        self.subs = {v: bus.subscriber(topics.exact("state", v), expect=VehicleState)
                     for v in vehicles}  # fmt: skip
        self.verdict_sub = bus.subscriber(topics.exact("verdict"), expect=Verdict)
        self.phase_sub = bus.subscriber(topics.exact("phase"), expect=FlightPhase)
        self.readable = Readable([*self.subs.values(), self.verdict_sub, self.phase_sub])
        self.observations: dict[str, Observation] = {}
        self.verdict: Verdict | None = None
        self.phase: FlightPhase | None = None
        self.phase_heard_s = -math.inf

    def read(self, now: float, states: bool = True) -> None:
        """The newest verdict and phase, and the states too when ``states``."""
        ready = self.readable.now()
        if states:
            for v, sub in self.subs.items():
                msg = sub.newest() if sub.socket in ready else None
                if msg is not None and msg.valid and msg.t_s <= now + FUTURE_TOLERANCE_S:
                    self.observations[v] = observation(msg)
        msg = self.verdict_sub.newest() if self.verdict_sub.socket in ready else None
        if msg is not None:
            self.verdict = msg
        msg = self.phase_sub.newest() if self.phase_sub.socket in ready else None
        if msg is not None:
            self.phase, self.phase_heard_s = msg, now

    def phase_view(self, now: float) -> PhaseView:
        p = self.phase
        if p is None:
            return PhaseView()
        return PhaseView(p.phase, p.reference_start_t_s, now - self.phase_heard_s <= PHASE_STALE_S)

    def phase_name(self, now: float) -> str | None:
        """The phase; a launcher silent for PHASE_STALE_S reads as ``abort`` in the air and
        ``done`` on the ground."""
        if self.phase is None:
            return None
        if now - self.phase_heard_s > PHASE_STALE_S and self.phase.phase != "connect":
            return "abort" if self.phase.phase not in ("arm", "disarm", "done") else "done"
        return self.phase.phase

    def action_for(self, vehicle: str, now: float) -> str | None:
        """The supervisor's action for ``vehicle`` from a fresh verdict (None: none fresh)."""
        v = self.verdict
        if v is None or now - v.t_s > v.valid_for_s:
            return None
        return v.action_for(vehicle)
