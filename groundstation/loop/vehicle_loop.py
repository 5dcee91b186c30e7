"""One vehicle's per-tick logic around its controller: modes, failsafes, latching.

The controller process runs one :class:`VehicleLoop` per vehicle of its radio; the in-process
simulator runs the same loops, so campaign results come from the loop that flies. Inputs are
plain arrays: the own state as an :class:`Observation` (10-state [p m, v m/s, q xyzw] with the
time it was measured), neighbours as 10-states, time on the flight clock [s].

Failsafes: ``cut`` latches until the flight ends (a phase on the ground: ``zero``/``idle``),
and a vehicle back on the floor after a crash (its reference still in the air) is cut;
``descend`` latches against ``track`` (a fresh ok verdict does not resume tracking). With the
own state older than ``own_stale_s`` the loop does not solve (an MPC predicting from an
ever older state flies blind): it sends mode ``stale`` and the link process's guard takes
the vehicle at once (a blind descent while no state comes, its guided descent once one does;
:mod:`groundstation.loop.link_guard`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from groundstation.loop.descent import EVADE_SPEED_M_S, LandingReference
from groundstation.loop.link_guard import column_clear, stacked
from groundstation.loop.modes import control_mode, on_floor

_STATUS = {"ok": "ok", "late": "ok", "fallback_plan": "fallback_plan"}
LANDED_AFTER_S = 0.5
DESCENT_GRACE_S = 2.0
COLUMN_RADIUS_M = 0.25
"""A neighbour closer than this horizontally and lower is in the vehicle's downwash column."""
COLUMN_WAIT_S = 20.0
RESTING_M = 0.03
AIRBORNE_M = 0.1
FALL_M_S = 1.5
"""Above the floor by AIRBORNE_M the vehicle has flown; on the floor (at rest) again within
FALL_WINDOW_S of a crash, sinking faster than FALL_M_S more than 5 cm above it (no landing
does: the guided sink is 0.25 m/s, the motor cut at 5 cm drops it at most 0.99 m/s) with a
tilt beyond CRASH_TILT_DEG seen (attitude control lost: a force the thrust cannot hold pushes
a level vehicle down, and it flies back once the force is gone), while tracking or holding a
reference still AIRBORNE_M above the floor: it crashed, and the loop cuts it, latched, so
the plan never lifts it off again in that flight."""
FALL_WINDOW_S = 1.0
CRASH_TILT_DEG = 60.0
OWN_STALE_FACTOR = 0.5
"""The own state older than this x supervisor.mocap_stale_s: no solve, the link guard flies
(the controller process's ``own_stale_s``, and the supervised simulator's)."""
LIFTOFF_THRUST = 1.3
LIFTOFF_RAMP_PER_S = 1.0
"""On the floor (within RESTING_M of it) the thrust is held to LIFTOFF_THRUST x weight, rising
by LIFTOFF_RAMP_PER_S x weight per second of resting: the plan, unable to move a resting
vehicle, would ask for full thrust and launch it; the ramp still lifts a vehicle that needs
more (a payload, a downward disturbance)."""

REHEARSED = ("arm",)
"""Phases in which a loop built with ``rehearse`` solves (and drops) the take-off's first tick
(not ``connect``: the solves would slow the start of the rest of the graph)."""


class Observation(NamedTuple):
    """A state estimate and when it was measured [s, flight clock]."""

    t_s: float
    x: np.ndarray


@dataclass(frozen=True)
class Tick:
    """What one tick decided. ``send``: False means send nothing (idle)."""

    mode: str
    thrust_n: float = 0.0
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    status: str = "ok"
    output: object = None
    reference_now: np.ndarray | None = None
    send: bool = True
    hover_thrust_n: float = math.nan  # thrust that holds the vehicle now (model + L1), N
    rehearsed: bool = False  # on the pads: the take-off's first solve was run, and dropped


class VehicleLoop:
    """The per-tick logic of one vehicle, without sockets or clocks (time comes in).

    ``leave_xy`` [m] is the sideways move that takes the vehicle out of the stack before a
    descent (pad minus slot), made only when another vehicle is above or below it within
    ``column_radius_m`` (a vehicle still over its pad, or already out, would be taken as far
    again: a five-stack aborted in its climb went from its pads at y = +-0.8 m to +-1.56 m,
    past the geofence); ``floor_z_m`` the height it lands at."""

    def __init__(
        self,
        controller,
        reference,
        floor_z_m: float,
        failsafe: str,
        own_stale_s: float,
        leave_xy=(0.0, 0.0),
        column_radius_m: float = COLUMN_RADIUS_M,
        rehearse: bool = False,
    ) -> None:
        self.controller = controller
        self.rehearse = rehearse
        self.reference = reference
        self.floor_z_m = floor_z_m
        self.failsafe = failsafe
        self.own_stale_s = own_stale_s
        self.leave_xy = np.asarray(leave_xy, dtype=float)
        self.column_radius_m = column_radius_m
        self.state = controller.initial_state()
        self.latched: str = ""
        self.landing: LandingReference | None = None
        self.hold_at: np.ndarray | None = None
        self.resting_since_s = math.nan
        self.flown = False  # above AIRBORNE_M since the flight began
        self.touched_down = False  # the landing ended on the floor
        self.fell_s = -math.inf  # last sinking faster than FALL_M_S in the air
        self.tilted_s = -math.inf  # last tilted beyond CRASH_TILT_DEG
        s = controller.settings
        self.offsets = s.step_s * np.arange(s.horizon_steps + 1)
        self.mass_g = controller.mass * controller.gravity

    def tick(
        self,
        t_s: float,
        own: Observation | None,
        neighbours: list[np.ndarray],
        phase: str | None,
        reference_start_t_s: float,
        phase_fresh: bool,
        action: str | None,
        deadline_ms: float = math.inf,
    ) -> Tick:
        mode = control_mode(phase, phase_fresh, action, self.failsafe)
        if mode in ("idle", "zero"):
            self.latched, self.landing, self.hold_at, self.flown = "", None, None, False
            self.touched_down = False
        elif self.latched == "cut" or (self.latched == "descend" and mode in ("track", "hold")):
            mode = self.latched
        if mode in ("idle", "zero") and phase in REHEARSED and self.rehearse:
            return self._rehearsal(mode, t_s, own, neighbours, deadline_ms)
        if mode == "idle":
            return Tick("idle", send=False)
        if mode in ("zero", "cut"):
            self.latched = "cut" if mode == "cut" else ""
            done = mode == "zero" or self.touched_down  # a landing's cut stays no failsafe
            return Tick(mode, status="ok" if done else "failsafe")
        if own is None or t_s - own.t_s > self.own_stale_s:
            # no state to solve from: the link guard flies the vehicle (blind, then guided)
            return Tick("stale", status="failsafe")
        x = own.x
        if mode == "descend":
            ref = self._landing(t_s, x, neighbours, evade=action == "evade")
            if ref is None:  # status ok: the landing is over, on the floor (no failsafe)
                self.latched = "cut"
                return Tick("cut", status="ok" if self.touched_down else "failsafe")
        elif mode == "hold":
            if self.hold_at is None:
                self.hold_at = x[:3].copy()
            ref = np.zeros((self.offsets.size, 6))
            ref[:, :3] = self.hold_at
        else:
            self.hold_at = None
            ref = self.reference.sample(t_s - reference_start_t_s + self.offsets)
        if mode in ("track", "hold") and self._came_down(t_s, x, ref[0]):
            self.latched = "cut"
            return Tick("cut", status="failsafe")
        self.state, out = self.controller.step(
            self.state, x, neighbours, t_s, ref, deadline_ms=deadline_ms, measured_t_s=own.t_s
        )
        status = _STATUS.get(out.status, "hover") if mode == "track" else "failsafe"
        u = out.u
        hover = self.mass_g - self.controller.mass * float(out.a_model[2] + out.a_sigma[2])
        if x[2] <= self.floor_z_m + RESTING_M:  # lift off gently, whatever the plan asks
            if math.isnan(self.resting_since_s):
                self.resting_since_s = t_s
            allowed = LIFTOFF_THRUST + LIFTOFF_RAMP_PER_S * (t_s - self.resting_since_s)
            u = np.r_[min(float(u[0]), allowed * self.mass_g), u[1:]]
        else:
            self.resting_since_s = math.nan
        return Tick(
            mode, float(u[0]), (float(u[1]), float(u[2]), float(u[3])), status, out, ref[0],
            hover_thrust_n=hover,
        )  # fmt: skip

    def _rehearsal(self, mode, t_s, own, neighbours, deadline_ms) -> Tick:
        """Idle or zero thrust, as ``mode`` says, and the solve of the take-off's first tick
        from the state on the pad, its result dropped (the controller state is not kept):
        the machine carries on the pads what it will carry in the air, so the late ticks
        measured there say whether the flight can keep its rates (the launcher's take-off
        check, groundstation.safety.prearm.timing_reasons)."""
        if own is not None and t_s - own.t_s <= self.own_stale_s:
            ref = self.reference.sample(self.offsets)
            self.controller.step(
                self.state, own.x, neighbours, t_s, ref, deadline_ms=deadline_ms,
                measured_t_s=own.t_s,
            )  # fmt: skip
        return Tick(mode, send=mode != "idle", rehearsed=True)

    def _came_down(self, t_s: float, x: np.ndarray, ref_now: np.ndarray) -> bool:
        """On the floor after a crash (a fall and a tilt), the reference still in the air."""
        self.flown = self.flown or bool(x[2] > self.floor_z_m + AIRBORNE_M)
        if x[5] < -FALL_M_S and x[2] > self.floor_z_m + 0.05:
            self.fell_s = t_s
        if 1.0 - 2.0 * (x[6] * x[6] + x[7] * x[7]) < math.cos(math.radians(CRASH_TILT_DEG)):
            self.tilted_s = t_s
        recent = min(self.fell_s, self.tilted_s)
        return (self.flown and t_s - recent <= FALL_WINDOW_S
                and on_floor(x[:3], x[3:6], self.floor_z_m)
                and bool(ref_now[2] > self.floor_z_m + AIRBORNE_M))  # fmt: skip

    def _landing(self, t_s: float, x: np.ndarray, neighbours, evade: bool = False):
        """The landing reference over the horizon, or None once landed (then: cut). The
        descent starts once the sideways move is done and no neighbour is below; ``evade``
        (the supervisor's action): the sideways move, or what is left of it, is fast."""
        self.latched = "descend"
        if self.landing is None:
            speed = EVADE_SPEED_M_S if evade else math.nan
            in_column = stacked(x, neighbours, self.column_radius_m)
            leave = self.leave_xy if in_column else np.zeros(2)
            self.landing = LandingReference(x[:3].copy(), leave, self.floor_z_m, t_s,
                                            leave_speed_m_s=speed)  # fmt: skip
        elif evade:
            self.landing = self.landing.evade(x, t_s)
        landing = self.landing
        if (not math.isfinite(landing.descend_from_s) and t_s >= landing.left_at_s
                and column_clear(x, neighbours, self.column_radius_m)):  # fmt: skip
            landing = self.landing = replace(landing, descend_from_s=t_s)
        landed = on_floor(x[:3], x[3:6], self.floor_z_m)
        if t_s > landing.end_s + DESCENT_GRACE_S or (
            landed and t_s > landing.descending_from_s + LANDED_AFTER_S
        ):
            self.touched_down = landed
            return None
        if t_s > landing.left_at_s + COLUMN_WAIT_S and not math.isfinite(landing.descend_from_s):
            return None  # the column never cleared: the supervisor's and the link's turn
        return landing.sample(t_s + self.offsets)
