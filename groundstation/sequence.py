"""The flight sequence, pure: the launcher's state machine and what each controller does.

Phases: ``connect`` (wait until every process is ready, mocap sees every vehicle and the
supervisor says ok) -> ``arm`` (zero-thrust setpoints release the firmware's thrust lock)
-> ``takeoff`` (once ``arm_s`` passed, the verdict still ok and the controllers keeping their
rates) -> ``formation_hold`` -> ``trajectory`` -> ``land`` (these four follow the
team reference from its time zero) -> ``disarm`` (zero thrust) -> ``done``.

``abort`` can be asked for in any phase. On the ground (connect, arm, disarm) it ends the
flight at once (``done``); in the air it enters ``abort``: every vehicle descends from where it
is to the floor (each first leaving the stack sideways: groundstation.loop.descent), then
``disarm``. A supervisor verdict of land or stop, or no fresh verdict,
aborts a flight in the air too. Every transition is returned, with its reason, for the log.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.loop.modes import AIRBORNE

GROUND = ("connect", "arm", "disarm", "done")


@dataclass(frozen=True)
class SequencePlan:
    """Durations of the flight [s]; the four reference phases come from the team reference."""

    takeoff_s: float
    settle_s: float
    trajectory_s: float
    land_s: float
    connect_timeout_s: float = 120.0
    arm_s: float = 0.5
    disarm_s: float = 0.5
    land_grace_s: float = 2.0
    abort_timeout_s: float = 45.0

    @classmethod
    def from_reference(cls, reference, **overrides) -> SequencePlan:
        """From a VehicleReference (every vehicle of a team shares its phase times)."""
        ph = reference.phase_times
        return cls(
            takeoff_s=ph["takeoff"][1] - ph["takeoff"][0],
            settle_s=ph["settle"][1] - ph["settle"][0],
            trajectory_s=ph["hold"][1] - ph["traverse"][0],
            land_s=ph["land"][1] - ph["land"][0],
            **overrides,
        )

    @property
    def reference_s(self) -> float:
        return self.takeoff_s + self.settle_s + self.trajectory_s + self.land_s


@dataclass(frozen=True)
class SequenceInputs:
    """What the launcher saw at ``t_s``.

    ``graph_ready``: every process ready, every vehicle seen; ``verdict``: the level of the
    latest fresh verdict, or None when none is fresh; ``landed``: every vehicle on the floor;
    ``abort``: a reason to abort (Ctrl-C, a crashed process), or ""; ``rates_kept``: on the
    pads, every controller keeps its rate (groundstation.safety.prearm.timing_reasons).
    """

    t_s: float
    graph_ready: bool = False
    verdict: str | None = None
    landed: bool = False
    abort: str = ""
    rates_kept: bool = True


@dataclass(frozen=True)
class SequenceState:
    phase: str = "connect"
    entered_t_s: float = 0.0
    reference_start_t_s: float = 0.0
    reason: str = ""

    @property
    def finished(self) -> bool:
        return self.phase == "done"


@dataclass(frozen=True)
class Transition:
    t_s: float
    source: str
    target: str
    reason: str


def start(t_s: float) -> SequenceState:
    return SequenceState("connect", t_s)


def advance(
    plan: SequencePlan, state: SequenceState, seen: SequenceInputs
) -> tuple[SequenceState, list[Transition]]:
    """The state after ``seen``; at most one transition per call."""
    target, reason = _next(plan, state, seen)
    if target is None:
        return state, []
    ref0 = seen.t_s if target == "takeoff" else state.reference_start_t_s
    new = SequenceState(target, seen.t_s, ref0, reason)
    return new, [Transition(seen.t_s, state.phase, target, reason)]


def _next(plan: SequencePlan, state: SequenceState, seen: SequenceInputs):
    phase, t = state.phase, seen.t_s
    in_phase = t - state.entered_t_s
    if phase == "done":
        return None, ""
    abort = seen.abort or _verdict_abort(state.phase, seen.verdict)
    if abort and phase not in ("abort", "disarm"):
        return ("abort", abort) if phase in AIRBORNE else ("done", abort)
    if phase == "connect":
        if seen.graph_ready and seen.verdict in ("ok", "warn"):
            return "arm", "every process ready, every vehicle seen, verdict ok"
        if in_phase > plan.connect_timeout_s:
            return "done", f"graph not ready after {plan.connect_timeout_s:g} s"
        return None, ""
    if phase == "arm":
        if seen.verdict not in ("ok", "warn"):  # a finding on the pads: never take off
            return "done", f"supervisor verdict {seen.verdict or 'missing'} before take-off"
        if in_phase >= plan.arm_s and seen.rates_kept:
            return "takeoff", "armed"
        return None, ""
    if phase == "abort":
        if seen.landed:
            return "disarm", "landed after abort"
        if in_phase > plan.abort_timeout_s:
            return "disarm", f"abort descent took over {plan.abort_timeout_s:g} s"
        return None, ""
    if phase == "disarm":
        return ("done", "disarmed") if in_phase >= plan.disarm_s else (None, "")
    return _reference_phase(plan, phase, t - state.reference_start_t_s, seen.landed)


def _verdict_abort(phase: str, verdict: str | None) -> str:
    if phase not in AIRBORNE or phase == "abort":
        return ""
    if verdict is None:
        return "no fresh supervisor verdict"
    if verdict in ("land", "stop"):
        return f"supervisor verdict {verdict}"
    return ""


def _reference_phase(plan: SequencePlan, phase: str, tau: float, landed: bool):
    ends = {
        "takeoff": plan.takeoff_s,
        "formation_hold": plan.takeoff_s + plan.settle_s,
        "trajectory": plan.takeoff_s + plan.settle_s + plan.trajectory_s,
    }
    following = {"takeoff": "formation_hold", "formation_hold": "trajectory", "trajectory": "land"}
    if phase in ends:
        return (following[phase], "reference phase over") if tau >= ends[phase] else (None, "")
    if phase == "land" and tau >= plan.reference_s:
        if landed:
            return "disarm", "landed"
        if tau >= plan.reference_s + plan.land_grace_s:
            return "disarm", f"not landed {plan.land_grace_s:g} s after the reference ended"
    return None, ""
