"""What every process of the graph shares: arguments, the flight clock, the bus, its flight
log, heartbeats, events, signals, and the crash wrapper.

Every process runs as ``python -m groundstation.processes.<kind> --config FILE --run-dir DIR
--name NAME [--target VEHICLE_OR_RADIO] [--epoch S] [--clock monotonic|wall] [--ipc-dir DIR]
[--parent-pid PID]``; ``--config`` is the resolved setup the launcher wrote into the run
directory (``config.toml``). The launcher passes all of them; by hand, ``--epoch`` must be the
launcher's (``MonotonicClock.epoch_s``) for the time stamps to agree.

SIGTERM (and SIGINT when run by hand) asks the process to stop: ``ctx.stopping`` turns true
and the process's loop ends, closes its log and exits. Under a launcher (``--parent-pid``),
SIGINT is ignored (Ctrl-C is the launcher's to handle: land first, then stop everyone), and
a process whose launcher has gone away (``ctx.orphaned``) stops on its own.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import signal
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from groundstation.bus.curve import load_credentials
from groundstation.bus.zmq_bus import Bus, address, report_drops
from groundstation.clock import make_clock
from groundstation.config import load_config
from groundstation.messages import FlightEvent, Heartbeat
from models.flightlog import FlightLogWriter

log = logging.getLogger(__name__)

HEARTBEAT_PERIOD_S = 0.1


@dataclass(frozen=True)
class ProcessArgs:
    config: Path
    run_dir: Path
    name: str
    target: str = ""
    epoch_s: float | None = None
    clock: str = "monotonic"
    ipc_dir: Path | None = None
    parent_pid: int | None = None
    nice: int = 0
    realtime: int = 0
    resume: bool = False  # restarted mid-flight: pick the flight up where it is
    standby: bool = False  # a hot standby (link processes): wait to take over

    def argv(self) -> list[str]:
        """The command-line arguments that parse back into these."""
        out = ["--config", str(self.config), "--run-dir", str(self.run_dir), "--name", self.name]
        if self.target:
            out += ["--target", self.target]
        if self.epoch_s is not None:
            out += ["--epoch", repr(self.epoch_s)]
        out += ["--clock", self.clock]
        if self.ipc_dir is not None:
            out += ["--ipc-dir", str(self.ipc_dir)]
        if self.parent_pid is not None:
            out += ["--parent-pid", str(self.parent_pid)]
        if self.nice:
            out += ["--nice", str(self.nice)]
        if self.realtime:
            out += ["--realtime", str(self.realtime)]
        if self.resume:
            out += ["--resume"]
        if self.standby:
            out += ["--standby"]
        return out


def parse_args(argv: Sequence[str] | None, kind: str) -> ProcessArgs:
    p = argparse.ArgumentParser(prog=f"python -m groundstation.processes.{kind}")
    p.add_argument("--config", type=Path, required=True, help="flight setup TOML")
    p.add_argument("--run-dir", type=Path, required=True, help="flight-log directory")
    p.add_argument("--name", default=kind, help="process name (log writer, heartbeat)")
    p.add_argument("--target", default="", help="the vehicle or radio this process serves")
    p.add_argument("--epoch", type=float, default=None, help="flight clock epoch, s")
    p.add_argument("--clock", choices=("monotonic", "wall"), default="monotonic")
    p.add_argument("--ipc-dir", type=Path, default=None, help="ipc socket directory")
    p.add_argument("--parent-pid", type=int, default=None, help="launcher pid")
    p.add_argument("--nice", type=int, default=0, help="scheduling niceness (0: unchanged)")
    p.add_argument("--realtime", type=int, default=0, help="SCHED_FIFO priority (0: none)")
    p.add_argument("--resume", action="store_true", help="restarted mid-flight (launcher)")
    p.add_argument("--standby", action="store_true", help="a hot standby link process")
    a = p.parse_args(argv)
    return ProcessArgs(
        a.config, a.run_dir, a.name, a.target, a.epoch, a.clock, a.ipc_dir, a.parent_pid,
        a.nice, a.realtime, a.resume, a.standby,
    )  # fmt: skip


class ProcessContext:
    """A process's shell: config, clock, bus (publisher), flight log, heartbeat, events."""

    def __init__(self, args: ProcessArgs, curve_server: bool = False) -> None:
        self.scheduling = "nice" if args.nice and set_niceness(args.nice) else "default"
        self.args = args
        self.name = args.name
        self.config = load_config(args.config)
        self.clock = make_clock(args.clock, args.epoch_s)
        curve = self.config.bus.curve
        self.curve = load_credentials(curve, server=curve_server) if curve else None
        self.address = address(self.config.bus, args.ipc_dir)
        self.bus = Bus(self.address, self.curve)
        self.pub = self.bus.publisher()
        self.log = FlightLogWriter(args.run_dir, args.name, append=True)
        self.state = "starting"
        self.stopping = False
        self._last_beat = -1e9
        self._reported_drops = 0
        self.liveness = None  # the held lock's stamp (groundstation.processes.standby)
        signal.signal(signal.SIGTERM, self._stop)
        if args.parent_pid is None:
            signal.signal(signal.SIGINT, self._stop)
        else:
            signal.signal(signal.SIGINT, signal.SIG_IGN)

    def _stop(self, signum, frame) -> None:
        self.stopping = True

    @property
    def orphaned(self) -> bool:
        """True when the launcher that started this process is gone."""
        return self.args.parent_pid is not None and os.getppid() != self.args.parent_pid

    @property
    def running(self) -> bool:
        return not self.stopping and not self.orphaned

    def ready(self) -> None:
        """Report ready; from here on run with real-time priority if the launcher asked."""
        if self.args.realtime:
            self.scheduling = set_realtime(self.args.realtime) or self.scheduling
        self.heartbeat("ready", force=True)

    def heartbeat(self, state: str | None = None, force: bool = False) -> None:
        """Publish a Heartbeat if HEARTBEAT_PERIOD_S passed (or ``force``/state change). A
        process holding a standby's lock passes its stamp on every call once it is ready:
        its loops call this on every pass."""
        if self.liveness is not None and self.state != "starting":
            self.liveness.touch()
        now = self.clock.now()
        changed = state is not None and state != self.state
        if state is not None:
            self.state = state
        if force or changed or now - self._last_beat >= HEARTBEAT_PERIOD_S:
            self._last_beat = now
            self.pub.publish(
                Heartbeat(
                    t_s=max(now, 0.0), seq=self.pub.seq(), process=self.name, state=self.state
                )
            )
            self._report_drops(now)

    def event(self, kind: str, vehicle: str = "", detail: str = "") -> None:
        """A FlightEvent on the bus and a row in this process's events log."""
        now = max(self.clock.now(), 0.0)
        self.pub.publish(
            FlightEvent(
                t_s=now, seq=self.pub.seq(), source=self.name, kind=kind, vehicle=vehicle,
                detail=detail,
            )
        )  # fmt: skip
        self.log.append_event(now, self.name, kind, vehicle, detail)

    def _report_drops(self, now: float) -> None:
        self._reported_drops = report_drops(self.bus, self._reported_drops, self.event)

    def close(self) -> None:
        self.log.close()
        self.bus.close()
        if self.orphaned and self.args.ipc_dir is not None:
            # the launcher is gone (killed): nobody else removes the run's socket directory;
            # every orphan tries on its way out (connected ipc sockets outlive their paths)
            shutil.rmtree(self.args.ipc_dir, ignore_errors=True)


def set_realtime(priority: int) -> str:
    """SCHED_FIFO at ``priority`` for every thread of this process (zmq's I/O threads too:
    a message is only as fast as the thread that moves it); "" when refused (logged)."""
    try:
        threads = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        threads = [0]
    try:
        for tid in threads:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        log.warning("SCHED_FIFO %d refused (%s); keeping the niceness", priority, exc)
        return ""
    return f"fifo {priority}"


def set_niceness(value: int) -> bool:
    """Set this process's niceness (negative: higher priority); a refusal is logged."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, value)
        return True
    except (OSError, AttributeError) as exc:
        log.warning("could not set niceness %d (%s); default priority", value, exc)
        return False


def run_process(kind: str, main: Callable[[ProcessContext], None], argv=None, **ctx_kw) -> int:
    """Parse arguments, build the context, run ``main``; a crash is logged, reported on the
    bus (heartbeat ``failed``, event ``crashed``) and gives exit code 1."""
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {kind} %(levelname)s %(message)s")
    args = parse_args(argv, kind)
    ctx = ProcessContext(args, **ctx_kw)
    code = 0
    profile_dir = os.environ.get(PROFILE_ENV)
    try:
        if profile_dir:
            _profiled(main, ctx, Path(profile_dir) / f"{ctx.name}.prof")
        else:
            main(ctx)
        ctx.heartbeat("done", force=True)
    except Exception as exc:
        code = 1
        log.error("%s crashed:\n%s", ctx.name, traceback.format_exc())
        try:
            ctx.event("crashed", "", f"{type(exc).__name__}: {exc}")
            ctx.heartbeat("failed", force=True)
        except Exception:
            log.error("could not report the crash on the bus")
    finally:
        ctx.close()
    return code


PROFILE_ENV = "GS_PROFILE_DIR"
"""With this environment variable set to a folder, every process runs under cProfile and
writes ``<folder>/<name>.prof`` when it ends (docs/runtime.md, "Where the time goes")."""


def _profiled(main: Callable[[ProcessContext], None], ctx: ProcessContext, out: Path) -> None:
    import cProfile

    profile = cProfile.Profile()
    try:
        profile.runcall(main, ctx)
    finally:
        out.parent.mkdir(parents=True, exist_ok=True)
        profile.dump_stats(str(out))


def main_of(kind: str, main: Callable[[ProcessContext], None], **ctx_kw) -> None:
    """``if __name__ == "__main__"`` body of a process module."""
    sys.exit(run_process(kind, main, **ctx_kw))
