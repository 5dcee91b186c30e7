"""The supervisor and the launcher's sequence inside the in-process simulation.

groundstation.sim flies without processes; with ``supervise`` it runs, on the simulated
clock, the same pure cores the runtime's supervisor and launcher run: the rules
(groundstation.safety.rules, judged every ``supervisor.verdict_period_s``; cuts latched,
the link guards' own cuts too, as the supervisor latches their ``vehicle_cut`` events) and the
flight sequence (groundstation.sequence: connect until the verdict is ok, arm, the reference
phases, ``abort`` on a land or stop verdict, disarm once everyone is on the floor). What the
processes publish is fed from the simulation: mocap states (``state/<v>``: accepted, or
refused by the gate and unseen), the
mocap health (frame rate, occlusion, rejected poses over the last second, at 4 Hz), each
controller's status and late ticks (``timing``, 10 Hz) and each radio link's counters
(``link``, 10 Hz). The team has no supervised processes: there are none to fall silent.

Times on the flight clock [s]; events as (t_s, source, kind, vehicle, detail) rows of the
flight log's event stream, named like the runtime's.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from groundstation import sequence as sq
from groundstation.loop.modes import on_floor
from groundstation.loop.radio_loop import PhaseView
from groundstation.messages import LinkStats, MocapHealth, TimingStats, VehicleState
from groundstation.safety import rules

HEALTH_PERIOD_S = 0.25  # the mocap process's MocapHealth period
HEALTH_WINDOW_S = 1.0
STATS_PERIOD_S = 0.1  # the link and controller processes' LinkStats and TimingStats periods


@dataclass
class _Counters:
    sent: int = 0
    lost: int = 0
    window: deque = field(default_factory=deque)  # (t_s, lost?) over the last stats period


class SimSupervisor:
    """The supervisor's rules and the launcher's sequence for one simulated flight."""

    def __init__(self, config, reference) -> None:
        """``reference``: one vehicle's VehicleReference (the team shares its phase times)."""
        names = tuple(config.vehicle_names)
        self.settings = config.supervisor
        rates = {v: config.radios[config.radio_of(v)].command_rate_hz for v in names}
        self.team = rules.Team(names, {}, rates)
        self.floors = {v: config.vehicles[v].pad_m[2] for v in names}
        self.radio_of = {v: config.radio_of(v) for v in names}
        self.plan = sq.SequencePlan.from_reference(reference)
        self.seq = sq.start(0.0)
        self.memory = rules.Memory()
        self.judgement: rules.Judgement | None = None
        self.judged_s = -math.inf
        self.next_verdict_s = 0.0
        self.next_health_s = HEALTH_PERIOD_S
        self.next_stats_s = {v: 0.0 for v in names}
        self.frames: deque = deque()  # (t_s, bodies seen) over the health window
        self.links = {v: _Counters() for v in names}
        self.level, self.keys = "", frozenset()
        self.events: list[tuple[float, str, str, str, str]] = []
        self.seq_no = 0

    # -- what the processes would publish ---------------------------------------------------

    def state(self, vehicle: str, t_s: float, x: np.ndarray, now_s: float, refused="") -> None:
        """A mocap state (10-state) measured at ``t_s``, arrived at ``now_s``: accepted, or
        ``refused`` by the outlier gate (then unseen, ``x`` the last estimate)."""
        msg = VehicleState(t_s=t_s, seq=self._seq(), vehicle=vehicle, source="mocap",
                           position_m=tuple(x[0:3]), velocity_m_s=tuple(x[3:6]),
                           quaternion_xyzw=tuple(x[6:10]), body_rates_rad_s=(0.0, 0.0, 0.0),
                           valid=not refused, refused=refused)  # fmt: skip
        self.memory = rules.remember_state(self.memory, msg, now_s, self.settings)

    def frame(self, t_s: float, seen: set[str], rejected: dict[str, int]) -> None:
        """A mocap frame reached the ground station at ``t_s`` with the bodies ``seen``;
        ``rejected``: each vehicle's cumulative count of poses the outlier gate refused."""
        self.frames.append((t_s, frozenset(seen)))
        while self.frames and self.frames[0][0] < t_s - HEALTH_WINDOW_S:
            self.frames.popleft()
        if t_s < self.next_health_s:
            return
        self.next_health_s = t_s + HEALTH_PERIOD_S
        n = len(self.frames)
        vs = self.team.vehicles
        occluded = tuple(sum(v not in s for _, s in self.frames) / n for v in vs)
        msg = MocapHealth(t_s=t_s, seq=self._seq(), source="sim", window_s=HEALTH_WINDOW_S,
                          frame_rate_hz=n / HEALTH_WINDOW_S, vehicles=vs,
                          occluded_fraction=occluded,
                          rejected=tuple(rejected.get(v, 0) for v in vs))  # fmt: skip
        self.memory = rules.remember_health(self.memory, msg, t_s)

    def controller(self, vehicle, t_s, status, solve_ms, late_ticks, period_ms) -> None:
        """A controller step of ``vehicle`` (its radio's cumulative late ticks)."""
        if t_s < self.next_stats_s[vehicle]:
            return
        msg = TimingStats(t_s=t_s, seq=self._seq(), process="sim", vehicle=vehicle,
                          period_ms=period_ms, solve_ms=solve_ms, late_ticks=late_ticks,
                          mocap_to_command_ms=math.nan, status=status)  # fmt: skip
        window = self.settings.controller_window_s
        self.memory = rules.remember_controller(self.memory, msg, t_s, window)
        self._link_stats(vehicle, t_s)
        self.next_stats_s[vehicle] = t_s + STATS_PERIOD_S

    def sent(self, vehicle: str, t_s: float, lost: bool) -> None:
        """A setpoint went out to ``vehicle`` (``lost``: it never arrived)."""
        c = self.links[vehicle]
        c.sent += 1
        c.lost += int(lost)
        c.window.append((t_s, lost))
        while c.window and c.window[0][0] < t_s - STATS_PERIOD_S:
            c.window.popleft()

    def _link_stats(self, vehicle: str, t_s: float) -> None:
        c = self.links[vehicle]
        recent = len(c.window)
        ratio = 1.0 - sum(lost for _, lost in c.window) / recent if recent else math.nan
        msg = LinkStats(t_s=t_s, seq=self._seq(), radio=self.radio_of[vehicle], vehicle=vehicle,
                        sent=c.sent, acked=c.sent - c.lost, lost=c.lost, latency_ms=math.nan,
                        ack_ratio=ratio)  # fmt: skip
        self.memory = rules.remember_link(self.memory, msg, t_s, self.settings)

    def link_cut(self, vehicle: str, t_s: float, source: str, why: str) -> None:
        """A link guard cut ``vehicle`` on its own (latched as the supervisor latches it)."""
        self.events.append((t_s, source, "vehicle_cut", vehicle, why))
        self.memory = rules.remember_cuts(self.memory, {vehicle: f"{source}: {why}"})

    # -- the verdict and the sequence -------------------------------------------------------

    def tick(self, t_s: float, observations) -> None:
        """Judge if a verdict is due, then advance the sequence; ``observations``: vehicle ->
        Observation (the newest accepted state)."""
        if t_s >= self.next_verdict_s:
            self._judge(t_s)
            self.next_verdict_s = max(self.next_verdict_s + self.settings.verdict_period_s, t_s)
        seen_all = all(v in observations for v in self.team.vehicles)
        landed = seen_all and all(  # a cut vehicle's motors are off: nothing to wait for
            v in self.memory.cut or on_floor(o.x[0:3], o.x[3:6], self.floors[v])
            for v, o in observations.items()
        )
        level = self.judgement.level if self._fresh(t_s) else None
        self.seq, moves = sq.advance(
            self.plan, self.seq, sq.SequenceInputs(t_s, seen_all, level, landed, "")
        )
        for tr in moves:
            self.events.append((t_s, "launcher", "phase", "",
                                f"{tr.source} -> {tr.target}: {tr.reason}"))  # fmt: skip

    def _judge(self, t_s: float) -> None:
        j = rules.judge(self.settings, self.team, self.memory, t_s)
        self.judgement, self.judged_s = j, t_s
        for vehicle, why in j.cut.items():
            self.events.append((t_s, "supervisor", "vehicle_cut", vehicle, why))
        self.memory = rules.remember_cuts(self.memory, j.cut)
        if j.level != self.level or j.keys != self.keys:
            acts = ", ".join(f"{v} {a}" for v, a in zip(j.vehicles, j.actions, strict=True))
            self.events.append((t_s, "supervisor", f"verdict_{j.level}", "",
                                "; ".join(j.reasons) + f" [{acts}]"))  # fmt: skip
            self.level, self.keys = j.level, j.keys

    def _fresh(self, t_s: float) -> bool:
        return self.judgement is not None and t_s - self.judged_s <= self.settings.verdict_valid_s

    def action_for(self, vehicle: str, t_s: float) -> str | None:
        """The vehicle's action in the newest fresh verdict (None: none fresh)."""
        return self.judgement.action_for(vehicle) if self._fresh(t_s) else None

    def phase(self) -> PhaseView:
        return PhaseView(self.seq.phase, self.seq.reference_start_t_s, True)

    @property
    def deadline_s(self) -> float:
        """The latest end of the flight the sequence allows [s] (connect excluded)."""
        p = self.plan
        return p.arm_s + p.reference_s + p.land_grace_s + p.abort_timeout_s + p.disarm_s

    def _seq(self) -> int:
        self.seq_no += 1
        return self.seq_no
