"""The message vocabulary: every value that crosses a process boundary, as a frozen dataclass.

Conventions for every message:

- ``t_s`` is the time of the measurement or decision in seconds on the flight clock, ``seq`` a
  per-publisher sequence number (>= 0).
- Positions and velocities are in the world frame W (z up, m, m/s); body rates in the body
  frame B (rad/s); quaternions are ``[qx, qy, qz, qw]`` (scalar last) rotating B into W.
- Vectors are tuples of Python floats (hashable, plain to serialise). Any real sequence,
  numpy arrays included, is accepted at construction and stored as such a tuple.
- Construction validates: vector lengths, finite numbers (a NaN thrust cannot be built), unit
  quaternions, counts >= 0, names and enumerated strings. A bad value raises MessageError.

Every field's unit and frame is in its ``doc`` metadata (``dataclasses.fields(cls)``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

Vec = tuple[float, ...]

Source = Literal["mocap", "plant", "replay"]
Refusal = Literal["", "jump", "swap", "flip", "bad"]
CommandStatus = Literal["ok", "fallback_plan", "hover", "failsafe"]
VerdictLevel = Literal["ok", "warn", "land", "stop"]
ProcessState = Literal["starting", "ready", "flying", "landing", "done", "failed"]
PhaseName = Literal[
    "connect", "arm", "takeoff", "formation_hold", "trajectory", "land", "disarm", "done", "abort"
]

QUATERNION_NORM_TOL = 1e-3
_MAX_COUNT = 2**64 - 1


class MessageError(ValueError):
    """A message field has a wrong type, length or value."""


Check = Callable[[Any, str], Any]


def _spec(check: Check, doc: str) -> Any:
    return dataclasses.field(metadata={"check": check, "doc": doc})


def _is_real(value: Any) -> bool:
    kind = type(value)
    if kind is float or kind is int:
        return True
    return kind is not bool and isinstance(value, numbers.Real)


def _real(value: Any, name: str) -> float:
    if not _is_real(value):
        raise MessageError(f"{name} must be a real number, got {type(value).__name__}")
    return float(value)


def finite(doc: str, ge: float | None = None, gt: float | None = None) -> Any:
    """A finite float field, optionally bounded below."""

    def check(value: Any, name: str) -> float:
        x = _real(value, name)
        if not math.isfinite(x):
            raise MessageError(f"{name} must be finite, got {x}")
        if ge is not None and x < ge:
            raise MessageError(f"{name} must be >= {ge}, got {x}")
        if gt is not None and x <= gt:
            raise MessageError(f"{name} must be > {gt}, got {x}")
        return x

    return _spec(check, doc)


def measured(doc: str) -> Any:
    """A float >= 0 that is NaN while not yet measured (never infinite or negative)."""

    def check(value: Any, name: str) -> float:
        x = _real(value, name)
        if math.isinf(x) or x < 0.0:
            raise MessageError(f"{name} must be >= 0 or NaN (not measured), got {x}")
        return x

    return _spec(check, doc)


def angle(doc: str) -> Any:
    """An angle in [-pi, pi] rad that is NaN while not yet measured."""

    def check(value: Any, name: str) -> float:
        x = _real(value, name)
        if not (math.isnan(x) or -math.pi <= x <= math.pi):
            raise MessageError(f"{name} must be in [-pi, pi] rad or NaN (not measured), got {x}")
        return x

    return _spec(check, doc)


def count(doc: str) -> Any:
    """An integer >= 0 that fits in an unsigned 64-bit word."""

    def check(value: Any, name: str) -> int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise MessageError(f"{name} must be an integer, got {type(value).__name__}")
        n = int(value)
        if not 0 <= n <= _MAX_COUNT:
            raise MessageError(f"{name} must be in [0, 2**64), got {n}")
        return n

    return _spec(check, doc)


def vector(n: int, doc: str) -> Any:
    """A tuple of ``n`` finite floats."""

    def check(value: Any, name: str) -> Vec:
        if type(value) is tuple and len(value) == n and all(type(v) is float for v in value):
            out = value
        elif (
            isinstance(value, str | bytes)
            or not hasattr(value, "__len__")
            or len(value) != n
            or not all(_is_real(v) for v in value)
        ):
            raise MessageError(f"{name} must hold {n} real numbers, got {value!r}")
        else:
            out = tuple(map(float, value))
        if not all(map(math.isfinite, out)):
            raise MessageError(f"{name} must be finite, got {out}")
        return out

    return _spec(check, doc)


def floats(doc: str) -> Any:
    """A tuple of any number of finite floats (lengths checked by the message)."""

    def check(value: Any, name: str) -> Vec:
        if isinstance(value, str | bytes) or not hasattr(value, "__len__"):
            raise MessageError(f"{name} must be a sequence of real numbers, got {value!r}")
        if not all(_is_real(v) for v in value):
            raise MessageError(f"{name} must hold real numbers only")
        out = tuple(map(float, value))
        if not all(map(math.isfinite, out)):
            raise MessageError(f"{name} must be finite")
        return out

    return _spec(check, doc)


def quaternion(doc: str) -> Any:
    """A unit quaternion ``[qx, qy, qz, qw]`` (norm within QUATERNION_NORM_TOL of 1)."""
    as_vector = vector(4, doc).metadata["check"]

    def check(value: Any, name: str) -> Vec:
        q = as_vector(value, name)
        norm = math.sqrt(sum(c * c for c in q))
        if abs(norm - 1.0) > QUATERNION_NORM_TOL:
            raise MessageError(f"{name} must be a unit quaternion, norm is {norm:.6g}")
        return q

    return _spec(check, doc)


def name(doc: str, allow_empty: bool = False) -> Any:
    """A string naming a vehicle, process or radio (non-empty unless ``allow_empty``)."""

    def check(value: Any, field_name: str) -> str:
        if not isinstance(value, str):
            raise MessageError(f"{field_name} must be a string, got {type(value).__name__}")
        if not value and not allow_empty:
            raise MessageError(f"{field_name} must not be empty")
        return value

    return _spec(check, doc)


def text(doc: str) -> Any:
    """Free text (may be empty)."""
    return name(doc, allow_empty=True)


def flag(doc: str) -> Any:
    """A Python bool."""

    def check(value: Any, name: str) -> bool:
        if not isinstance(value, bool):
            raise MessageError(f"{name} must be a bool, got {type(value).__name__}")
        return value

    return _spec(check, doc)


def choice(options: Any, doc: str) -> Any:
    """One of the strings of a ``Literal`` type."""
    allowed = typing.get_args(options)

    def check(value: Any, name: str) -> str:
        if not isinstance(value, str) or value not in allowed:
            raise MessageError(f"{name} is {value!r}; must be one of {', '.join(allowed)}")
        return value

    return _spec(check, doc)


def strings(doc: str) -> Any:
    """A tuple of strings."""

    def check(value: Any, name: str) -> tuple[str, ...]:
        if not isinstance(value, list | tuple):
            raise MessageError(f"{name} must be a list or tuple of strings")
        out = tuple(value)
        for i, item in enumerate(out):
            if not isinstance(item, str):
                raise MessageError(f"{name}[{i}] must be a string, got {type(item).__name__}")
        return out

    return _spec(check, doc)


@dataclass(frozen=True, kw_only=True)
class Message:
    """Fields common to every message; subclasses add theirs (keyword-only construction)."""

    t_s: float = finite("time of the measurement or decision, s on the flight clock", ge=0.0)
    seq: int = count("per-publisher sequence number")

    def __post_init__(self) -> None:
        for field_name, label, check in _checks(type(self)):
            raw = getattr(self, field_name)
            value = check(raw, label)
            if value is not raw:
                object.__setattr__(self, field_name, value)


def _default(value: Any, spec: Any) -> Any:
    """``spec`` (a field made by the helpers above) with a default, for fields added later."""
    return dataclasses.field(default=value, metadata=spec.metadata)


@functools.cache
def _checks(cls: type[Message]) -> tuple[tuple[str, str, Check], ...]:
    return tuple(
        (f.name, f"{cls.__name__}.{f.name}", f.metadata["check"]) for f in dataclasses.fields(cls)
    )


@dataclass(frozen=True, kw_only=True)
class VehicleState(Message):
    """One vehicle's measured (mocap), simulated (plant) or replayed state."""

    vehicle: str = name("vehicle name as in the config")
    source: Source = choice(Source, "where the state comes from: mocap, plant or replay")
    position_m: Vec = vector(3, "body origin position, world frame, m")
    velocity_m_s: Vec = vector(3, "body origin velocity, world frame, m/s")
    quaternion_xyzw: Vec = quaternion("attitude [qx, qy, qz, qw], body to world")
    body_rates_rad_s: Vec = vector(3, "angular velocity, body frame, rad/s (zeros if unknown)")
    valid: bool = flag(
        "False when the body was occluded or its pose refused (fields then hold the last estimate)"
    )
    refused: Refusal = _default(
        "",
        choice(
            Refusal,
            "why the outlier gate refused the pose (valid False; groundstation/loop/estimator"
            ".py); '' when accepted or occluded",
        ),
    )


@dataclass(frozen=True, kw_only=True)
class Command(Message):
    """A thrust and body-rate setpoint for one vehicle (the paper's input u)."""

    vehicle: str = name("vehicle name as in the config")
    thrust_n: float = finite("collective thrust along body z, N", ge=0.0)
    body_rates_rad_s: Vec = vector(3, "body-rate setpoint [wx, wy, wz], body frame, rad/s")
    status: CommandStatus = choice(
        CommandStatus,
        "ok: solver result; fallback_plan: shifted previous plan; hover; failsafe",
    )
    state_t_s: float = finite("t_s of the state the command was computed from, s", ge=0.0)


@dataclass(frozen=True, kw_only=True)
class CommandBatch(Message):
    """One tick of a controller process: a command per vehicle of its radio, on the private
    socket to that radio's link process. ``t_s`` is the tick's start; fields are aligned per
    vehicle (``body_rates_rad_s`` holds 3 numbers per vehicle)."""

    radio: str = name("radio name as in the config")
    vehicles: tuple[str, ...] = strings("vehicle names, in the radio's order")
    thrust_n: Vec = floats("collective thrust along body z per vehicle, N")
    body_rates_rad_s: Vec = floats("body-rate setpoints [wx, wy, wz] per vehicle, rad/s")
    hover_thrust_n: Vec = floats("thrust that holds each vehicle now (model + L1), N")
    status: tuple[str, ...] = strings("per vehicle: ok, fallback_plan, hover or failsafe")
    modes: tuple[str, ...] = strings("per vehicle loop mode: zero, track, hold, descend, cut")
    state_t_s: Vec = floats("per vehicle: t_s of the state the command used, s (0: none)")
    deadline_s: float = finite("the tick's deadline: the command is late after it, s", ge=0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        n = len(self.vehicles)
        sizes = (len(self.thrust_n), len(self.hover_thrust_n), len(self.status),
                 len(self.modes), len(self.state_t_s), len(self.body_rates_rad_s) / 3)  # fmt: skip
        if any(size != n for size in sizes):
            raise MessageError(f"CommandBatch: fields must hold one entry per vehicle ({n})")
        if any(t < 0.0 for t in self.thrust_n):
            raise MessageError("CommandBatch.thrust_n must be >= 0")


@dataclass(frozen=True, kw_only=True)
class Reference(Message):
    """A desired position, velocity and yaw of one vehicle at ``t_s``."""

    vehicle: str = name("vehicle name as in the config")
    position_m: Vec = vector(3, "desired position, world frame, m")
    velocity_m_s: Vec = vector(3, "desired velocity, world frame, m/s")
    yaw_rad: float = finite("desired yaw about world z, rad")


VerdictAction = Literal["ok", "warn", "hold", "land", "evade", "cut"]
VERDICT_ACTIONS: tuple[str, ...] = typing.get_args(VerdictAction)
ACTION_LEVEL: dict[str, str] = {"ok": "ok", "warn": "warn", "hold": "warn", "land": "land",
                                "evade": "land", "cut": "stop"}  # fmt: skip
"""The team level a vehicle action implies at least (hold has no level of its own: warn;
evade is a landing whose sideways move is fast: land)."""
_LEVEL_ACTION = {"ok": "ok", "warn": "warn", "land": "land", "stop": "cut"}
_LEVEL_ORDER = ("ok", "warn", "land", "stop")


@dataclass(frozen=True, kw_only=True)
class Verdict(Message):
    """The supervisor's decision, acted on for ``valid_for_s`` after t_s.

    ``level`` is the team's worst (ok < warn < land < stop) for consumers that act on the
    team; ``vehicles`` and ``actions`` (aligned) say what each vehicle must do: ok, warn,
    hold (hold its position), land (leave the stack sideways, then descend), evade (land, but
    leave the column at once and fast: a cut or lost vehicle is in it) or cut (zero thrust).
    ``level`` is never below what the worst action implies (cut -> stop, land and evade ->
    land, hold or warn -> warn). Use :meth:`action_for`.
    """

    level: VerdictLevel = choice(VerdictLevel, "ok, warn, land (everyone lands) or stop (cut)")
    reasons: tuple[str, ...] = strings("why the level is not ok (empty when ok)")
    valid_for_s: float = finite("how long after t_s a radio process may act on it, s", gt=0.0)
    vehicles: tuple[str, ...] = _default((), strings("vehicles with an action, config names"))
    actions: tuple[str, ...] = _default(
        (), strings("per vehicle: ok, warn, hold, land, evade or cut")
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.vehicles) != len(self.actions):
            raise MessageError(
                f"Verdict: {len(self.vehicles)} vehicles but {len(self.actions)} actions"
            )
        for v, action in zip(self.vehicles, self.actions, strict=True):
            if action not in VERDICT_ACTIONS:
                raise MessageError(
                    f"Verdict.actions: {v} is {action!r}; must be one of "
                    + ", ".join(VERDICT_ACTIONS)
                )
            if _LEVEL_ORDER.index(ACTION_LEVEL[action]) > _LEVEL_ORDER.index(self.level):
                raise MessageError(f"Verdict: {v} is {action!r} but the level is {self.level}")

    def action_for(self, vehicle: str) -> str:
        """The vehicle's action; a vehicle not listed gets the one ``level`` implies (ok and
        warn as they are, land -> land, stop -> cut)."""
        for v, action in zip(self.vehicles, self.actions, strict=True):
            if v == vehicle:
                return action
        return _LEVEL_ACTION[self.level]


@dataclass(frozen=True, kw_only=True)
class LinkStats(Message):
    """Radio link counters of one vehicle, cumulative since the link opened."""

    radio: str = name("radio name as in the config")
    vehicle: str = name("vehicle name as in the config")
    sent: int = count("packets sent")
    acked: int = count("packets acknowledged by the vehicle")
    lost: int = count("packets given up on (no acknowledgement)")
    latency_ms: float = measured("recent round-trip latency, ms (NaN before the first ack)")
    ack_ratio: float = _default(
        math.nan, measured("recent acked / sent, 0..1 (NaN: the link knows no acks)")
    )
    battery_v: float = _default(
        math.nan, measured("vehicle battery voltage under load (pm.vbat), V (NaN: unknown)")
    )
    thrust_n: float = _default(
        math.nan, measured("collective thrust of the last setpoint sent, N (NaN: unknown)")
    )
    onboard_yaw_rad: float = _default(
        math.nan,
        angle("vehicle's own yaw estimate at connection, before any external pose, rad "
              "(about world z, counted from its heading at power-on; NaN: not read)"),
    )  # fmt: skip

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.acked + self.lost > self.sent:
            raise MessageError(
                f"LinkStats: acked + lost ({self.acked} + {self.lost}) exceeds sent ({self.sent})"
            )
        if self.ack_ratio > 1.0:
            raise MessageError(f"LinkStats.ack_ratio must be <= 1, got {self.ack_ratio}")


@dataclass(frozen=True, kw_only=True)
class TimingStats(Message):
    """Loop timing of one process (and vehicle, for per-vehicle controllers)."""

    process: str = name("process name")
    vehicle: str = name("vehicle name, or empty for a process-wide figure", allow_empty=True)
    period_ms: float = finite("measured period of the last tick, ms", ge=0.0)
    solve_ms: float = finite("compute time of the last tick, ms", ge=0.0)
    late_ticks: int = count("ticks that overran their period, cumulative")
    mocap_to_command_ms: float = measured("mocap frame to command sent, ms (NaN: no frame yet)")
    status: str = name("solver or loop status of the last tick, e.g. ok")


@dataclass(frozen=True, kw_only=True)
class Heartbeat(Message):
    """A process saying it is alive and in which phase."""

    process: str = name("process name")
    state: ProcessState = choice(ProcessState, "phase of the process")


@dataclass(frozen=True, kw_only=True)
class FlightEvent(Message):
    """Something worth a line in the flight log (collision, takeoff, verdict change, ...)."""

    source: str = name("process or component that saw it")
    kind: str = name("event kind, a short identifier, e.g. collision")
    vehicle: str = name("vehicle concerned, or empty", allow_empty=True)
    detail: str = text("human-readable detail")


@dataclass(frozen=True, kw_only=True)
class MocapFrame(Message):
    """One frame of a simulated motion-capture system (the mock plant's sensor model).

    ``t_s`` is the capture time; the frame is published when it becomes available (after the
    sensor latency). Body i has position ``positions_m[3i:3i+3]`` (world, m) and attitude
    ``quaternions_xyzw[4i:4i+4]``; an occluded body is absent.
    """

    bodies: tuple[str, ...] = strings("rigid-body names, as the mocap system calls them")
    positions_m: Vec = floats("3 per body: position, world frame, m")
    quaternions_xyzw: Vec = floats("4 per body: attitude [qx, qy, qz, qw], body to world")

    def __post_init__(self) -> None:
        super().__post_init__()
        n = len(self.bodies)
        if len(self.positions_m) != 3 * n or len(self.quaternions_xyzw) != 4 * n:
            raise MessageError(
                f"MocapFrame: {n} bodies need {3 * n} positions and {4 * n} quaternion numbers"
            )
        for i in range(n):
            q = self.quaternions_xyzw[4 * i : 4 * i + 4]
            if abs(math.sqrt(sum(c * c for c in q)) - 1.0) > QUATERNION_NORM_TOL:
                raise MessageError(f"MocapFrame: body {self.bodies[i]} quaternion is not unit")


@dataclass(frozen=True, kw_only=True)
class LinkSetpoint(Message):
    """A setpoint on a mock radio link: cflib ``send_setpoint``'s four arguments.

    ``t_s`` is when it left the radio process; the mock plant applies the link's latency and
    loss from there.
    """

    radio: str = name("radio name as in the config")
    vehicle: str = name("vehicle name as in the config")
    roll_deg_s: float = finite("roll argument (rate mode: body x rate), deg/s")
    pitch_deg_s: float = finite("pitch argument (rate mode: body y rate), deg/s")
    yawrate_deg_s: float = finite("yawrate argument (the firmware negates it), deg/s")
    thrust_counts: int = count("thrust command, counts 0..65535")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.thrust_counts > 65535:
            raise MessageError(f"LinkSetpoint.thrust_counts {self.thrust_counts} > 65535")


@dataclass(frozen=True, kw_only=True)
class FlightPhase(Message):
    """The launcher's flight sequence, republished a few times per second.

    The team reference's time zero (start of take-off) is ``reference_start_t_s`` on the
    flight clock (0 until take-off starts). In ``abort`` every vehicle descends from where it
    is; in ``disarm`` and ``done`` the motors get zero thrust.
    """

    phase: PhaseName = choice(PhaseName, "phase of the flight sequence")
    reference_start_t_s: float = finite("flight time of the reference's t = 0, s", ge=0.0)
    reason: str = text("why the phase was entered (abort reason, ...)")


@dataclass(frozen=True, kw_only=True)
class ControlDiagnostics(Message):
    """What a controller step modelled and planned (for the viewer; a few per second)."""

    vehicle: str = name("vehicle name as in the config")
    a_model_m_s2: Vec = vector(3, "modelled interaction acceleration, world frame, m/s^2")
    a_sigma_m_s2: Vec = vector(3, "L1 disturbance estimate, world frame, m/s^2 (zeros: no L1)")
    plan_positions_m: Vec = floats("MPC predicted positions, 3 per stage, world frame, m")
    solve_ms: float = finite("compute time of the step, ms", ge=0.0)
    status: str = name("controller status of the step")

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.plan_positions_m) % 3:
            raise MessageError("ControlDiagnostics.plan_positions_m needs 3 numbers per stage")


def _counts(doc: str) -> Any:
    """A tuple of integers >= 0."""
    one = count(doc).metadata["check"]

    def check(value: Any, name: str) -> tuple[int, ...]:
        if isinstance(value, str | bytes) or not hasattr(value, "__len__"):
            raise MessageError(f"{name} must be a sequence of integers, got {value!r}")
        return tuple(one(v, f"{name}[{i}]") for i, v in enumerate(value))

    return _spec(check, doc)


@dataclass(frozen=True, kw_only=True)
class MocapHealth(Message):
    """The mocap process's view of its source, a few times per second.

    Over the last ``window_s`` before ``t_s``: the measured frame rate and, per vehicle
    (aligned with ``vehicles``), the fraction of frames without its rigid body (occluded) and
    the cumulative count of poses the outlier gate rejected (jump, swap, flip: published with
    ``valid = False``).
    """

    source: str = name("the configured mocap source, e.g. vicon or mock")
    window_s: float = finite("length of the window the figures cover, s", gt=0.0)
    frame_rate_hz: float = measured("frames received per second, Hz (NaN: fewer than 2)")
    vehicles: tuple[str, ...] = strings("vehicle names, config order")
    occluded_fraction: Vec = floats("per vehicle: frames without its body / frames, 0..1")
    rejected: tuple[int, ...] = _counts("per vehicle: poses rejected by the gate, cumulative")

    def __post_init__(self) -> None:
        super().__post_init__()
        n = len(self.vehicles)
        if len(self.occluded_fraction) != n or len(self.rejected) != n:
            raise MessageError(f"MocapHealth: fields must hold one entry per vehicle ({n})")
        if any(not 0.0 <= f <= 1.0 for f in self.occluded_fraction):
            raise MessageError("MocapHealth.occluded_fraction must be in [0, 1]")


MESSAGE_TYPES: dict[str, type[Message]] = {
    cls.__name__: cls
    for cls in (
        VehicleState,
        Command,
        CommandBatch,
        Reference,
        Verdict,
        LinkStats,
        TimingStats,
        Heartbeat,
        FlightEvent,
        MocapFrame,
        LinkSetpoint,
        FlightPhase,
        ControlDiagnostics,
        MocapHealth,
    )
}
