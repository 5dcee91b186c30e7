"""The launcher: config -> the process graph -> the flight sequence -> shutdown by pid.

``launch(LaunchOptions(config_path))`` makes a run directory, starts every process of
:func:`groundstation.processes.graph.process_graph` (``python -m ...``, one flight clock
epoch for all), waits until each reports ready and mocap sees every vehicle and the verdict is
ok, then runs :mod:`groundstation.sequence` at 50 Hz, publishing the phase. A child that
exits, a ``failed`` heartbeat, Ctrl-C or a bad verdict aborts: the team descends and
disarms. Then every child gets SIGTERM, and SIGKILL after ``shutdown_timeout_s``; nothing is
left running. A second Ctrl-C skips the landing. Returns a :class:`FlightReport`.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from groundstation import compose
from groundstation import sequence as sq
from groundstation.bus import topics
from groundstation.bus.curve import load_credentials
from groundstation.bus.zmq_bus import Bus, address, report_drops
from groundstation.clock import MonotonicClock
from groundstation.config import load_config
from groundstation.config.dump import write_config
from groundstation.errors import SetupError
from groundstation.flight_meta import flight_meta_of
from groundstation.flight_report import FlightReport, summarize
from groundstation.keyboard import KEY_HELP, StopKey
from groundstation.loop.modes import AIRBORNE, on_floor
from groundstation.messages import (
    FlightEvent,
    FlightPhase,
    Heartbeat,
    LinkStats,
    TimingStats,
    VehicleState,
    Verdict,
)
from groundstation.preflight import check_setup
from groundstation.processes.children import Children
from groundstation.processes.common import ProcessArgs, set_niceness, set_realtime
from groundstation.processes.graph import (
    LAUNCHER,
    LAUNCHER_PRIORITY,
    SUPERVISOR_NICE,
    ProcessSpec,
    controller_name,
    process_graph,
)
from groundstation.processes.viewer import recording_path
from groundstation.residuals import residual_for
from groundstation.run_dirs import check_socket_room, fresh_run_dir, fresh_socket_dir
from groundstation.safety.prearm import prearm_reasons, timing_check
from models.flightlog import FlightLogWriter

LOOP_PERIOD_S = 0.02
ARM_SETTLE_S = 0.1
"""Late ticks count from this long after ``arm`` began (the controllers have heard of it)."""
DROP_REPORT_S = 1.0  # how often the launcher reports the bus frames it dropped [s]
RESOLVED_CONFIG = "config.toml"
LAUNCHER_NICE = SUPERVISOR_NICE
SEEN_FRESH_S = 0.5
READY_STATES = ("ready", "flying", "landing")
VERDICT_GRACE = 3.0
"""The launcher ends a flight for want of verdicts only after VERDICT_GRACE x valid_for_s: the
controllers and radios enforce the verdict heartbeat themselves, strictly; the launcher only
sequences, and a stall of its own must not look like a silent supervisor."""


@dataclass(frozen=True)
class LaunchOptions:
    config_path: Path
    run_root: Path | None = None
    viewer_mode: str | None = None
    connect_timeout_s: float = 180.0
    shutdown_timeout_s: float = 5.0
    raise_priority: bool = True
    realtime: bool = False
    restart_delay_s: float = 0.0
    standbys: bool = True  # a hot standby beside the bus, mocap and each link process
    say: Callable[[str], None] = lambda line: None
    on_phase: Callable[[str, Launcher], None] | None = None


@dataclass
class Observed:
    """What the launcher has seen on the bus."""

    process_state: dict[str, str] = field(default_factory=dict)
    states: dict[str, VehicleState] = field(default_factory=dict)
    verdict: Verdict | None = None
    onboard_yaw_rad: dict[str, float] = field(default_factory=dict)  # per vehicle, NaN: unread
    late: dict[str, list[tuple[float, int]]] = field(default_factory=dict)  # controller timing
    timing_late: tuple[str, ...] = ()  # the last take-off timing check's late vehicles


class Launcher:
    def __init__(self, options: LaunchOptions) -> None:
        self.options = options
        self.config = load_config(options.config_path)
        if options.viewer_mode is not None:
            self.config = replace(
                self.config, viewer=replace(self.config.viewer, mode=options.viewer_mode)
            )
        self.specs = process_graph(self.config, standby=options.standbys)
        self.refs = compose.references(self.config)
        for vehicle in self.config.vehicle_names:
            residual_for(self.config, vehicle)  # a missing model: SetupError now
        check_setup(self.config)  # the hardware answers: before any directory or process
        check_socket_room(self.config)
        root = options.run_root or self.config.logging.directory
        self.ipc_dir = None  # private sockets are ipc whatever the bus's transport
        self.run_dir = fresh_run_dir(Path(root), self.config.formation.name)
        try:
            self._setup(options)
        except BaseException:  # a setup error leaves no run or socket directory behind
            self._remove_dirs(self.run_dir)
            raise

    def _setup(self, options: LaunchOptions) -> None:
        # the one resolved setup every child loads (overrides included)
        self.config_file = write_config(self.config, self.run_dir / RESOLVED_CONFIG)
        if self.config.bus.ipc_dir is None:
            self.ipc_dir = fresh_socket_dir()
        self.clock = MonotonicClock()
        self.processes = Children(self.run_dir, self._args, lambda k, d: self._event(k, "", d),
                                  options.restart_delay_s)  # fmt: skip
        self.abort_reason = ""
        self.interrupts = 0
        self.plan = sq.SequencePlan.from_reference(
            next(iter(self.refs.values())), connect_timeout_s=options.connect_timeout_s
        )
        self.log = FlightLogWriter(self.run_dir, LAUNCHER, meta=self._meta())
        self.seen = Observed()
        self.transitions: list[sq.Transition] = []
        self.prearm: list[str] | None = None  # the last pre-arm reasons (None: not checked)
        self._drops, self._drops_reported_s = 0, -math.inf  # bus frames dropped, reported

    def _meta(self) -> dict:
        return flight_meta_of(
            self.config,
            self.run_dir.name,
            processes=[s.name for s in self.specs],
            clock_epoch_monotonic_s=self.clock.epoch_s,
        )

    # --- children ---------------------------------------------------------------------------

    def _args(self, spec: ProcessSpec) -> ProcessArgs:
        nice = spec.nice if self.options.raise_priority else 0
        realtime = spec.realtime if self.options.realtime else 0
        return ProcessArgs(
            self.config_file, self.run_dir, spec.name, spec.target, self.clock.epoch_s,
            "monotonic", self.ipc_dir, os.getpid(), nice, realtime,
        )  # fmt: skip

    def start(self) -> None:
        for spec in self.specs:
            self.processes.spawn(spec)

    @property
    def children(self):
        """Name -> Child (spec, popen, output file, exit code, restarts)."""
        return self.processes.by_name

    def pid(self, name: str) -> int:
        return self.processes.pid(name)

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one child (tests kill processes mid-flight with it)."""
        self.processes.kill(name, sig)

    def cpu_seconds(self) -> dict[str, float]:
        return self.processes.cpu_seconds()

    def _poll_children(self) -> str:
        """Reason to abort: a critical child that exited (restarted if it may be) or reports
        failed. A non-critical one (the viewer) is a warning in the events, not an abort."""
        reason = self.processes.poll(restart=self.interrupts < 2)
        critical = {s.name for s in self.specs if s.critical}
        failed = [n for n, s in self.seen.process_state.items()
                  if s == "failed" and n in critical]  # fmt: skip
        if reason or not failed:
            return reason
        return f"process {failed[0]} failed {self.processes.last_error(failed[0])}".strip()

    def shutdown(self) -> dict[str, int]:
        """Stop every child by pid (bounded by shutdown_timeout_s); exit codes."""
        codes = self.processes.stop(self.options.shutdown_timeout_s)
        self._remove_dirs()
        return codes

    def _remove_dirs(self, run_dir: Path | None = None) -> None:
        """Remove the socket directory (and ``run_dir``, after a failed setup)."""
        for path in (self.ipc_dir, run_dir):
            if path is not None:
                shutil.rmtree(path, ignore_errors=True)

    # --- the flight -------------------------------------------------------------------------

    def _interrupt(self, signum, frame) -> None:
        self.interrupts += 1
        self.abort_reason = self.abort_reason or "interrupted (Ctrl-C)"

    def emergency_stop(self, reason: str) -> None:
        """Stop every vehicle now (no landing): the flight ends and every controller and link
        process sends zero thrust (the launcher's second Ctrl-C does the same)."""
        self.interrupts = max(self.interrupts, 2)
        self.abort_reason = self.abort_reason or f"emergency stop ({reason})"
        self._event("emergency_stop", "", reason)

    def _event(self, kind: str, vehicle: str, detail: str) -> None:
        now = max(self.clock.now(), 0.0)
        self.log.append_event(now, LAUNCHER, kind, vehicle, detail)
        if hasattr(self, "pub"):
            self.pub.publish(FlightEvent(t_s=now, seq=self.pub.seq(), source=LAUNCHER,
                                         kind=kind, vehicle=vehicle, detail=detail))  # fmt: skip

    def _read_bus(self) -> None:
        for msg in self.beats.drain():
            self.seen.process_state[msg.process] = msg.state
        for v, sub in self.state_subs.items():
            msg = sub.recv()
            if msg is not None and msg.valid:
                self.seen.states[v] = msg
        msg = self.verdict_sub.recv()
        if msg is not None:
            self.seen.verdict = msg
        for v, sub in self.link_subs.items():
            msg = sub.recv()
            if msg is not None and v not in self.seen.onboard_yaw_rad:
                self.seen.onboard_yaw_rad[v] = msg.onboard_yaw_rad  # read once, at connection
        keep = self.config.supervisor.prearm.timing_window_s
        for v, sub in self.timing_subs.items():
            samples = self.seen.late.setdefault(v, [])
            for msg in sub.drain():
                samples.append((msg.t_s, msg.late_ticks))
            while samples and samples[-1][0] - samples[0][0] > keep + 0.15:
                samples.pop(0)

    def _inputs(self, now: float) -> sq.SequenceInputs:
        ready = all(self.seen.process_state.get(s.name) in READY_STATES for s in self.specs)
        fresh = {v: s for v, s in self.seen.states.items() if now - s.t_s <= SEEN_FRESH_S}
        names = set(self.config.vehicle_names)
        seen_all = set(fresh) == names
        if seen_all and self.state.phase == "connect" and set(self.seen.onboard_yaw_rad) == names:
            pads = {v: self.config.vehicles[v].pad_m for v in self.config.vehicle_names}
            reasons = prearm_reasons(self.config.supervisor.prearm, pads, fresh,
                                     self.seen.onboard_yaw_rad)  # fmt: skip
            if reasons != self.prearm:
                self._event("prearm", "", "; ".join(reasons) or "every vehicle on its pad")
                self.options.say("refusing to arm: " + "; ".join(reasons) if reasons
                                 else "pre-arm checks pass")  # fmt: skip
            self.prearm = reasons
            seen_all = not reasons
        elif self.state.phase == "connect":
            seen_all = False  # the link processes' first LinkStats carry the onboard yaws
        v = self.seen.verdict
        level = v.level if v is not None and now - v.t_s <= VERDICT_GRACE * v.valid_for_s else None
        cut = {n for n, a in zip(v.vehicles, v.actions, strict=True) if a == "cut"} if level else ()
        landed = all(  # a cut vehicle's motors are off (latched): nothing to wait for
            n in cut or (n in fresh and on_floor(fresh[n].position_m, fresh[n].velocity_m_s,
                                                 self.config.vehicles[n].pad_m[2]))
            for n in self.config.vehicle_names
        )  # fmt: skip
        abort = self._poll_children()
        self.abort_reason = self.abort_reason or abort
        abort = self.abort_reason
        check = self.state.phase == "arm" and self.config.supervisor.prearm.timing_check
        kept = self._rates_kept(now) if check else True
        return sq.SequenceInputs(now, ready and seen_all, level, landed, abort, kept)

    def _rates_kept(self, now: float) -> bool:
        """The take-off check of the controllers' timing in ``arm``, where they rehearse the
        take-off's first solve (groundstation.safety.prearm.timing_check); after
        ``timing_wait_s`` of a machine that does not keep the rates, the flight ends on the
        ground."""
        limits = self.config.supervisor.prearm
        since = self.state.entered_t_s + ARM_SETTLE_S  # the solves have begun
        late = {v: [x for x in s if x[0] >= since] for v, s in self.seen.late.items()}
        check = timing_check(limits, self.rates_hz, late)
        if set(check.late) != set(self.seen.timing_late):  # a change, not every percent
            lines = check.late_lines()
            self._event("prearm_timing", "", "; ".join(lines) or "every controller keeps up")
        self.seen.timing_late = tuple(check.late)
        waited = now - since
        if check.late and waited > limits.timing_window_s + limits.timing_wait_s:
            lines = check.late_lines()
            self.abort_reason = self.abort_reason or (
                f"not taking off: the controllers do not keep their rates on this machine "
                f"({'; '.join(lines)}; at most {limits.late_tick_max_fraction:.0%}, "
                f"supervisor.prearm; {waited:.1f} s on the pads; docs/runtime.md)"
            )
        return check.kept

    @property
    def mock_hardware(self) -> bool:
        """Every radio's dongle is the fake one and the mocap source is the mock plant's."""
        cfg = self.config
        return cfg.mocap.source == "mock" and all(r.dongle == "fake" for r in cfg.radios.values())

    @property
    def phase(self) -> str:
        return self.state.phase

    def run(self) -> FlightReport:
        previous = signal.signal(signal.SIGINT, self._interrupt)
        self.stop_key = StopKey()
        say = self.options.say
        niceness = os.getpriority(os.PRIO_PROCESS, 0)
        policy = os.sched_getscheduler(0), os.sched_getparam(0)
        if self.options.raise_priority:
            set_niceness(LAUNCHER_NICE)
        try:
            self._open_bus()
            self.start()
            say(f"run directory: {self.run_dir}")
            if self.stop_key.active:
                say(KEY_HELP)
            say(f"started {len(self.children)} processes; waiting until every one is ready "
                "(the first run compiles each controller's C code, cached afterwards)")  # fmt: skip
            self.state = sq.start(self.clock.now())
            self._fly(say)
        finally:
            signal.signal(signal.SIGINT, previous)
            self.stop_key.close()
            if self.options.realtime:
                _restore_scheduling(*policy)
            if self.options.raise_priority:
                set_niceness(niceness)
            self._finish_phase()
            cpu = self.cpu_seconds()
            codes = self.shutdown()
            self._close_bus()
            self.log.close()
        rec = (
            recording_path(self.config, self.run_dir) if self.config.viewer.mode == "save" else None
        )
        aborted = next((t.reason for t in self.transitions if t.target == "abort"), "")
        return summarize(self.config, self.run_dir, self.refs, self.transitions, codes, rec,
                         aborted or self.abort_reason, cpu)  # fmt: skip

    def _fly(self, say) -> None:
        if self.options.realtime:
            set_realtime(LAUNCHER_PRIORITY)
        t_next = self.clock.now()
        while not self.state.finished and self.interrupts < 2:
            self.processes.wait(t_next - self.clock.now())
            now = self.clock.now()
            if now < t_next:  # a child exited: restart it now, the sequence keeps its pace
                self._poll_now()
                continue
            self._read_bus()
            if self.stop_key.pressed():
                self.emergency_stop("stop key pressed")
            if now - self._drops_reported_s >= DROP_REPORT_S:
                self._drops_reported_s = now
                self._drops = report_drops(self.bus, self._drops, self._event)
            self.state, changes = sq.advance(self.plan, self.state, self._inputs(now))
            for tr in changes:
                self.transitions.append(tr)
                self._event("phase", "", f"{tr.source} -> {tr.target}: {tr.reason}")
                say(f"[{tr.t_s:7.2f} s] {tr.source} -> {tr.target} ({tr.reason})")
                if self.options.on_phase is not None:
                    self.options.on_phase(tr.target, self)
            self._publish_phase(now)
            t_next = max(t_next + LOOP_PERIOD_S, now)

    def _poll_now(self) -> None:
        self.abort_reason = self.abort_reason or self._poll_children()

    def _publish_phase(self, now: float) -> None:
        s = self.state
        self.pub.publish(FlightPhase(t_s=now, seq=self.pub.seq(), phase=s.phase,
                                     reference_start_t_s=s.reference_start_t_s,
                                     reason=s.reason))  # fmt: skip
        flying = s.phase in AIRBORNE
        self.pub.publish(Heartbeat(t_s=now, seq=self.pub.seq(), process=LAUNCHER,
                                   state="flying" if flying else "ready"))  # fmt: skip

    def _finish_phase(self) -> None:
        """Tell every controller the flight is over (zero thrust) before stopping them."""
        if not (hasattr(self, "pub") and hasattr(self, "state")):
            return
        self.state = replace(self.state, phase="done")
        end = self.clock.now() + 0.3
        while self.clock.now() < end:
            self._publish_phase(self.clock.now())
            time.sleep(LOOP_PERIOD_S)

    def _open_bus(self) -> None:
        curve = self.config.bus.curve
        creds = load_credentials(curve) if curve else None
        self.bus = Bus(address(self.config.bus, self.ipc_dir), creds)
        self.pub = self.bus.publisher()
        self.beats = self.bus.subscriber(topics.stream_prefix("heartbeat"), expect=Heartbeat)
        self.state_subs = {
            v: self.bus.subscriber(topics.exact("state", v), latest=True, expect=VehicleState)
            for v in self.config.vehicle_names
        }
        self.verdict_sub = self.bus.subscriber(topics.exact("verdict"), latest=True,
                                               expect=Verdict)  # fmt: skip
        self.link_subs = {
            v: self.bus.subscriber(topics.exact("link", v), latest=True, expect=LinkStats)
            for v in self.config.vehicle_names
        }
        self.timing_subs = {
            v: self.bus.subscriber(
                topics.exact("timing", controller_name(r), v), expect=TimingStats
            )  # fmt: skip
            for r, radio in self.config.radios.items()
            for v in radio.vehicles
        }
        radios = self.config.radios.values()
        self.rates_hz = {v: r.command_rate_hz for r in radios for v in r.vehicles}

    def _close_bus(self) -> None:
        if hasattr(self, "bus"):
            self.bus.close()


def _restore_scheduling(policy: int, param) -> None:
    try:
        for tid in (int(t) for t in os.listdir("/proc/self/task")):
            os.sched_setscheduler(tid, policy, param)
    except (OSError, AttributeError):
        pass


def launch(options: LaunchOptions) -> FlightReport:
    """Fly the config's flight through the whole process graph; see the module docstring."""
    return Launcher(options).run()


def run_cli(
    config: str | Path,
    viewer: str | None = None,
    run_root: str | Path | None = None,
    realtime: bool = False,
    mock_only: bool = False,
) -> int:
    """``groundstation dry-run`` / ``fly``: launch, print progress and the summary; exit code
    0 when the flight completed, 1 when it was aborted or a vehicle failed safe.
    ``mock_only`` refuses a config with real hardware (the dry-run)."""
    options = LaunchOptions(
        Path(config), Path(run_root) if run_root else None, viewer, realtime=realtime, say=_say
    )
    launcher = Launcher(options)
    if mock_only and not launcher.mock_hardware:
        raise SetupError(f"{config}: a dry-run needs the fake dongle on every radio "
                         '(dongle = "fake") and the mock mocap source')  # fmt: skip
    report = launcher.run()
    _say(report.text())
    return 0 if report.completed else 1


def _say(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()
