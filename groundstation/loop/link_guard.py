"""What the link process sends each vehicle: its controller's command, or a failsafe of its own.

The link process owns what must survive a controller crash. Per vehicle, every loop:

- **forward** the newest command of the vehicle's controller while it keeps coming;
- **cut** (zero thrust, latched until the flight ends) on the supervisor's ``cut`` action,
  on no fresh verdict when the configured failsafe is ``cut``, or when the controller itself
  reports a cut (so a controller that resumes cannot re-thrust a cut vehicle);
- **take over** when the controller reports no state for the vehicle (mode ``stale``), or
  when the controller is gone (:meth:`LinkGuard.controller_lost`: the link
  process sees the controller's socket disconnect, at once) or has been silent for
  ``takeover_s`` in the air (a stall):
  a guided descent (:func:`guided_command`): a PD on height around a holding thrust that
  starts at the vehicle's last commanded hover thrust (which includes the downwash and L1
  compensation it was flying with) and follows what the vehicle really needs, estimated by
  a vertical-velocity observer (:func:`observe_hold`) from the motion-capture state: a hover
  thrust that was wrong is corrected instead of held (one 1.8 x the weight lifted a vehicle
  to 3.7 m in a dry-run), and so is the downwash the vehicle leaves behind when it moves
  out of the stack (held, it lifted a bottom vehicle 0.22-0.29 m). The holding thrust stays
  within ``hover_band`` of the weight, never above ``free_hover_max`` of it with nobody
  above (no downwash to carry), and the command is free to go down to 0.6 of the weight
  when the height asks for less; at its
  height it first moves sideways by its ``leave_xy`` (out of
  the stack, tilting at most ``max_tilt_rad``; not when no other vehicle is above or below
  it within ``column_radius_m``: out of every column already, as after a first guard's move
  when a standby's fresh guard takes the vehicle again), then holds until the column below it is
  clear, then sinks at ``sink_m_s`` to the floor, then cuts. Latched until the vehicle is
  down, whatever the phase (a disarm never cuts a vehicle the guard is still landing),
  except for a takeover on ``stale`` alone: when the controller flies the vehicle again
  (its state came back) within ``stale_resume_s`` of the takeover, the guard hands the
  vehicle back, at most ``max_stale_resumes`` times a flight (a gap of a few mocap frames
  is a transient, not the end of the vehicle's flight: under load six lost frames had
  landed every vehicle of a dry-run);
- **hand over** instead of sinking when the radio's ``takeover`` is ``high_level_land``:
  once the sideways move is done and the column below is clear, with a fresh state, the
  vehicle's landing goes to its onboard high-level commander (mode ``handover``: the link
  sends ``send_notify_setpoint_stop`` then ``land`` to the floor height over the height /
  ``handover_speed_m_s``, at least ``min_handover_s``), which flies it from the onboard
  estimate the link's external poses feed and turns the motors off at the end. From then on
  the guard sends it nothing (a setpoint would take it back), except one emergency stop
  (mode ``estop``) on a cut by the supervisor or its controller. Stacked vehicles are
  handed over one by one, lowest first, as their columns clear;
- **blind** descent while no fresh state exists (mocap or bus loss): levelling rates
  dead-reckoned from the last attitude seen (zero without one), thrust
  ``blind_fraction`` of the hover thrust (the hover thrust itself for a vehicle that was
  last seen above another: it holds rather than sinks onto it), for at most
  ``blind_window_s`` (the restart window of the mocap and bus processes), then the guided
  descent if a state came back, else cut; a vehicle still above another (its last seen
  position against the others' newest) is not cut onto it: it holds on for at most
  ``blind_hold_s`` while the one below leaves its column.

On the ground (arm, disarm, done) a silent controller means zero thrust; before ``connect``
ends nothing is sent. A (re)started guard counts silence from its own start, so a restarted
link process resumes forwarding instead of cutting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from groundstation.loop.modes import AIRBORNE, on_floor

GRAVITY_M_S2 = 9.81
MAX_LEAD_M = 0.15
LANDED = "landed: "  # the start of a cut that ends a landing (not a failsafe of its own)
HANDED_BACK = "state back after"  # the event that starts a stale takeover's hand-back


@dataclass(frozen=True)
class GuardSettings:
    """Gains and bounds of the link process's own failsafe flight."""

    takeover_s: float = 0.1  # controller silence (a stall) that starts the guided descent [s]
    failsafe: str = "land"  # "land" or "cut": what no fresh verdict means in the air
    takeover: str = "guided"  # "guided" or "high_level_land": who flies the descent down
    handover_speed_m_s: float = 0.3  # mean descent speed of a handed-over landing [m/s]
    min_handover_s: float = 1.0  # shortest handed-over landing [s]
    sink_m_s: float = 0.25  # guided descent speed [m/s]
    column_radius_m: float = 0.15  # a vehicle closer than this horizontally is in the column
    blind_fraction: float = 0.92  # blind descent thrust / hover thrust
    blind_window_s: float = 0.6  # longest blind descent before cutting [s]
    blind_hold_s: float = 2.0  # longest blind hold above another vehicle before cutting [s]
    stale_resume_s: float = 0.25  # a stale takeover this young is handed back [s]
    max_stale_resumes: int = 3  # hand-backs per vehicle and flight; then it stays latched
    state_stale_s: float = 0.05  # a state older than this is no guide [s]
    kp_z: float = 6.0  # [1/s^2]
    kv_z: float = 4.0  # [1/s]
    observer_rad_s: float = 16.0  # bandwidth of the holding-thrust observer (double pole) [rad/s]
    thrust_lag_s: float = 0.06  # the observer's thrust lag: motors (~0.05 s) and links [s]
    hover_band: tuple[float, float] = (0.8, 2.0)  # accepted hover thrust / weight
    free_hover_max: float = 1.2  # hover thrust / weight with nobody above (no downwash)
    above_radius_m: float = 0.3  # a vehicle above closer than this horizontally blows on it
    k_level: float = 6.0  # body-rate command per radian of tilt [1/s]
    max_rate_rad_s: float = 3.0
    thrust_band: tuple[float, float] = (0.6, 1.3)  # thrust bounds / hover thrust
    done_grace_s: float = 40.0  # longest takeover before cutting [s]
    kp_xy: float = 2.0  # [1/s^2]
    kv_xy: float = 2.5  # [1/s]
    max_tilt_rad: float = 0.15  # of the sideways move
    leave_tolerance_m: float = 0.05  # the sideways move is done this close to its target


@dataclass(frozen=True)
class Sent:
    """One setpoint to send: thrust [N], body rates [rad/s], status, and the guard's mode;
    mode ``handover`` is no setpoint but the hand-over of ``landing`` (height [m, world],
    duration [s]) to the onboard high-level commander, mode ``estop`` the emergency stop."""

    thrust_n: float
    rates: tuple[float, float, float]
    status: str
    mode: str  # forward | zero | cut | takeover | blind | handover | estop
    landing: tuple[float, float] | None = None


ZERO_RATES = (0.0, 0.0, 0.0)


@dataclass
class VehicleGuard:
    """What the guard remembers of one vehicle."""

    last_command_s: float
    hover_thrust_n: float = math.nan
    latched: str = ""  # "" | "cut" | "takeover" | "handover" (for good)
    estopped: bool = False  # a handed-over vehicle was sent the emergency stop
    takeover_t0_s: float = math.nan
    stale_only: bool = False  # the takeover began on a stale command, the controller alive
    resumes: int = 0  # stale takeovers handed back this flight
    z_ref_m: float = math.nan
    hold_n: float = math.nan  # the observer's holding thrust [N]
    vz_hat_m_s: float = math.nan  # the observer's vertical velocity [m/s, world]
    thrust_sent_n: float = math.nan  # the guided thrust sent last tick [N]
    thrust_felt_n: float = math.nan  # the thrust the vehicle makes, behind its lag [N]
    blind_since_s: float = math.nan
    ref_t_s: float = math.nan
    xy_ref: tuple[float, float] | None = None  # where the sideways move goes [m]
    left: bool = False  # the sideways move is done
    thrusting: bool = True  # a (re)started guard assumes its vehicle may be flying
    events: list[str] = field(default_factory=list)


def level_rates(
    q_xyzw, k_level: float, max_rate: float, roll_ref: float = 0.0, pitch_ref: float = 0.0
) -> tuple[float, float, float]:
    """Body rates [rad/s] that bring roll and pitch [rad] to their references (yaw rate
    zero); small angles, so body rates stand in for the Euler rates."""
    qx, qy, qz, qw = q_xyzw
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx))))
    p = max(-max_rate, min(max_rate, k_level * (roll_ref - roll)))
    q = max(-max_rate, min(max_rate, k_level * (pitch_ref - pitch)))
    return (p, q, 0.0)


def tilt_towards(x: np.ndarray, xy_ref, s: GuardSettings) -> tuple[float, float]:
    """Roll and pitch references [rad] that fly the 10-state ``x`` to ``xy_ref`` [m, world]:
    a PD on position to an acceleration, tilted into by a_x = g pitch, a_y = -g roll (yaw
    near zero), bounded to ``max_tilt_rad``."""
    ax = s.kp_xy * (xy_ref[0] - x[0]) - s.kv_xy * x[3]
    ay = s.kp_xy * (xy_ref[1] - x[1]) - s.kv_xy * x[4]
    lim = s.max_tilt_rad
    pitch = max(-lim, min(lim, ax / GRAVITY_M_S2))
    roll = max(-lim, min(lim, -ay / GRAVITY_M_S2))
    return roll, pitch


def guided_command(
    x: np.ndarray,
    z_ref_m: float,
    vz_ref_m_s: float,
    hold_n: float,
    mass_kg: float,
    bounds_n: tuple[float, float],
    s: GuardSettings,
    xy_ref=None,
) -> tuple[float, tuple[float, float, float]]:
    """Thrust [N] and body rates holding ``z_ref_m`` (and sinking at ``vz_ref_m_s``) from the
    10-state ``x`` [p, v, q xyzw]: ``hold_n`` [N], the thrust that holds the vehicle level,
    plus ``mass_kg`` times the PD's acceleration, over the tilt, within ``bounds_n``; level
    attitude, or tilted towards ``xy_ref`` [m] when given."""
    a_z = s.kp_z * (z_ref_m - x[2]) + s.kv_z * (vz_ref_m_s - x[5])
    demand = (hold_n + mass_kg * a_z) / cos_tilt(x)
    thrust = min(max(demand, bounds_n[0]), bounds_n[1])
    roll, pitch = tilt_towards(x, xy_ref, s) if xy_ref is not None else (0.0, 0.0)
    return thrust, level_rates(x[6:10], s.k_level, s.max_rate_rad_s, roll, pitch)


def cos_tilt(x: np.ndarray) -> float:
    """Body z . world z of the 10-state ``x``, at least 0.5 (60 degrees)."""
    qx, qy = x[6], x[7]
    return max(1.0 - 2.0 * (qx * qx + qy * qy), 0.5)


def observe_hold(
    hold_n: float,
    vz_hat_m_s: float,
    x: np.ndarray,
    thrust_n: float,
    mass_kg: float,
    dt_s: float,
    bandwidth_rad_s: float,
) -> tuple[float, float]:
    """One step of the holding-thrust observer: the vertical point mass
    m dv_z/dt = T cos(tilt) - H, with H [N] the thrust that holds the vehicle (its weight
    minus any downwash or other vertical force on it) unknown and constant, observed from
    the measured v_z of ``x`` under the thrust ``thrust_n`` [N] sent over the last ``dt_s``
    [s]. A Luenberger observer with both poles at -``bandwidth_rad_s``; returns the new
    (H [N], v_z estimate [m/s])."""
    w = bandwidth_rad_s
    innovation = float(x[5]) - vz_hat_m_s
    vz_hat = vz_hat_m_s + dt_s * (
        (thrust_n * cos_tilt(x) - hold_n) / mass_kg + 2.0 * w * innovation
    )
    hold = hold_n - dt_s * w * w * mass_kg * innovation
    return hold, vz_hat


def nobody_above(x: np.ndarray, others: list[np.ndarray], radius_m: float) -> bool:
    """No other vehicle above ``x`` within ``radius_m`` horizontally (no downwash on it)."""
    for o in others:
        if o[2] > x[2] and math.hypot(o[0] - x[0], o[1] - x[1]) < radius_m:
            return False
    return True


def column_clear(x: np.ndarray, others: list[np.ndarray], radius_m: float) -> bool:
    """No other vehicle below ``x`` within ``radius_m`` horizontally."""
    for o in others:
        if o[2] < x[2] and math.hypot(o[0] - x[0], o[1] - x[1]) < radius_m:
            return False
    return True


def stacked(x: np.ndarray, others: list[np.ndarray], radius_m: float) -> bool:
    """Another vehicle above or below ``x`` within ``radius_m`` horizontally: a landing from
    ``x`` leaves the column sideways first (alone in its column, it descends in place)."""
    return not (nobody_above(x, others, radius_m) and column_clear(x, others, radius_m))


class LinkGuard:
    """The guard of every vehicle of one link process (pure: time and inputs come in)."""

    def __init__(
        self,
        vehicles,
        settings: GuardSettings,
        floors: dict,
        now_s: float,
        weights_n: dict | None = None,
        assume_thrusting: bool = True,
        leave_xy: dict | None = None,
    ) -> None:
        """``floors``: vehicle -> floor height [m]; ``weights_n``: vehicle -> m g [N], the
        hover thrust until a controller has sent one; ``assume_thrusting``: a guard that
        (re)starts mid-flight must assume its vehicles may be in the air (the simulator,
        whose vehicles start on the floor, passes False); ``leave_xy``: vehicle -> the
        sideways move [m] out of the stack before its descent (pad minus slot)."""
        self.settings = settings
        self.floors = dict(floors)
        self.leave_xy = {v: tuple(map(float, d)) for v, d in (leave_xy or {}).items()}
        weights = weights_n or {}
        self.weights = dict(weights)
        self.vehicles = {
            v: VehicleGuard(last_command_s=now_s, hover_thrust_n=weights.get(v, math.nan),
                            thrusting=assume_thrusting)
            for v in vehicles
        }  # fmt: skip

    def controller_lost(self) -> None:
        """The controller process is gone: every vehicle counts as silent from now on."""
        for g in self.vehicles.values():
            g.last_command_s = -math.inf

    def command_arrived(
        self,
        vehicle: str,
        now_s: float,
        hover_thrust_n: float,
        thrust_n: float,
        mode: str = "track",
    ) -> None:
        """The controller's newest command for ``vehicle`` arrived at ``now_s`` (a ``stale``
        one carries no thrust of the vehicle's: what it flew before stands). A hover thrust
        outside ``hover_band`` of the vehicle's weight is taken at the band's edge."""
        g = self.vehicles[vehicle]
        g.last_command_s = now_s
        if mode == "stale":
            return
        g.thrusting = thrust_n > 0.0
        if math.isfinite(hover_thrust_n) and hover_thrust_n > 0.0:
            weight = self.weights.get(vehicle, math.nan)
            if math.isfinite(weight):
                lo, hi = self.settings.hover_band
                hover_thrust_n = min(max(hover_thrust_n, lo * weight), hi * weight)
            g.hover_thrust_n = hover_thrust_n

    def decide(
        self,
        vehicle: str,
        now_s: float,
        command: Sent | None,
        own: tuple[float, np.ndarray] | None,
        others: list[np.ndarray],
        phase: str | None,
        action: str | None,
    ) -> Sent | None:
        """What to send ``vehicle`` now (None: nothing). ``command`` is the controller's
        newest command not yet sent (None: none new); ``own`` its newest state (t_s, x);
        ``action`` the supervisor's fresh action for it (None: no fresh verdict)."""
        s, g = self.settings, self.vehicles[vehicle]
        if phase is None or phase == "connect":
            return command
        if g.latched == "handover":
            return self._handed_over(g, action, command)
        if phase not in AIRBORNE and g.latched == "takeover":
            return self._takeover(g, vehicle, now_s, own, others)  # down first, then disarm
        if phase not in AIRBORNE:
            self._release(g)
            g.resumes = 0
            return Sent(0.0, ZERO_RATES, "ok", "zero") if command is None else command
        cut = action == "cut" or (action is None and s.failsafe == "cut")
        if cut:
            return self._cut(g, "cut by the supervisor")
        if command is not None and command.mode == "cut":
            # status ok: the end of a landing its controller flew, on the floor (LANDED: no
            # failsafe, not reported as one)
            return self._cut(g, f"{LANDED}motors off by its controller" if command.status == "ok"
                             else "cut by its controller")  # fmt: skip
        if g.latched == "cut":
            return Sent(0.0, ZERO_RATES, "failsafe", "cut")
        silent = now_s - g.last_command_s > s.takeover_s
        stale = command is not None and command.mode == "stale"  # the loop has no state
        if g.latched == "takeover" and silent:
            g.stale_only = False
        if self._hand_back(g, now_s, command, silent):
            return command
        if g.latched != "takeover" and not silent and not stale:
            return command
        if g.latched != "takeover" and not self._airborne(vehicle, g, own):
            return Sent(0.0, ZERO_RATES, "failsafe", "zero")
        if g.latched != "takeover":
            g.latched, g.takeover_t0_s, g.stale_only = "takeover", now_s, stale
            why = "controller has no state" if stale else "controller silent"
            g.events.append(f"{why}: the link process flies a guided descent")
        return self._takeover(g, vehicle, now_s, own, others)

    def _hand_back(self, g: VehicleGuard, now_s: float, command: Sent | None, silent) -> bool:
        """Whether a young takeover on ``stale`` ends: the controller flies again."""
        s = self.settings
        flying = command is not None and command.mode not in ("stale", "cut")
        if not (g.latched == "takeover" and g.stale_only and flying and not silent):
            return False
        age = now_s - g.takeover_t0_s
        if age > s.stale_resume_s or g.resumes >= s.max_stale_resumes:
            g.stale_only = False  # latched for good from now on
            return False
        g.resumes += 1
        g.events.append(f"{HANDED_BACK} {age:.3f} s: the controller flies again "
                        f"({g.resumes} of {s.max_stale_resumes})")  # fmt: skip
        self._release(g)
        return True

    @staticmethod
    def _release(g: VehicleGuard) -> None:
        """Forget a takeover (the flight ended, or a stale one was handed back)."""
        g.latched, g.takeover_t0_s, g.blind_since_s = "", math.nan, math.nan
        g.xy_ref, g.left, g.stale_only = None, False, False
        g.z_ref_m, g.ref_t_s = math.nan, math.nan
        g.hold_n, g.vz_hat_m_s, g.thrust_sent_n = math.nan, math.nan, math.nan
        g.thrust_felt_n = math.nan

    def _airborne(self, vehicle: str, g: VehicleGuard, own) -> bool:
        """Whether a silent controller's vehicle may be in the air: it was last commanded
        thrust, and its state (when known) is not at rest on the floor."""
        if not g.thrusting:
            return False
        if own is None:
            return True
        x = own[1]
        return not on_floor(x[:3], x[3:6], self.floors[vehicle])

    @staticmethod
    def _handed_over(g: VehicleGuard, action: str | None, command: Sent | None) -> Sent | None:
        """Nothing for a vehicle its onboard commander lands, but one emergency stop when it
        is cut (a zero setpoint would take it back, and the link drops it)."""
        by_controller = command is not None and command.mode == "cut"
        if g.estopped or not (action == "cut" or by_controller):
            return None
        g.estopped = True
        by = "its controller" if by_controller else "the supervisor"
        g.events.append(f"cut by {by} while handed over: emergency stop")
        return Sent(0.0, ZERO_RATES, "failsafe", "estop")

    def _blind_rates(self, g: VehicleGuard, own, now_s: float) -> tuple[float, float, float]:
        """Body rates that level the vehicle without a state: zero rates hold whatever tilt
        it had (rate mode), and a tilted vehicle then accelerates sideways (2.5 m/s seen in a
        dry-run). From the last attitude seen, levelling at k_level tilts it as
        e^(-k_level t): the rates of that decay, dead-reckoned from the blind start."""
        if own is None:
            return ZERO_RATES
        s = self.settings
        decay = math.exp(-s.k_level * max(now_s - g.blind_since_s, 0.0))
        p, q, _ = level_rates(own[1][6:10], s.k_level, s.max_rate_rad_s)
        return (p * decay, q * decay, 0.0)

    def _cut(self, g: VehicleGuard, why: str) -> Sent:
        if g.latched != "cut":
            g.events.append(why)
        g.latched = "cut"
        return Sent(0.0, ZERO_RATES, "failsafe", "cut")

    def _takeover(self, g, vehicle, now_s, own, others) -> Sent:
        s = self.settings
        hover = g.hover_thrust_n
        if not math.isfinite(hover):
            return self._cut(g, "no hover thrust known: cut")
        weight = self.weights.get(vehicle, math.nan)
        weight = weight if math.isfinite(weight) else g.hover_thrust_n
        free = own is not None and nobody_above(own[1], others, s.above_radius_m)
        if free:
            hover = min(hover, s.free_hover_max * weight)  # no downwash to carry
        if math.isfinite(g.hold_n):
            hover = g.hold_n  # what the observer has learnt beats what was last commanded
        if now_s - g.takeover_t0_s > s.done_grace_s:
            return self._cut(g, "guided descent timed out: cut")
        if own is None or now_s - own[0] > s.state_stale_s:
            if math.isnan(g.blind_since_s):
                g.blind_since_s = now_s
                g.events.append("no state: blind descent")
            # sink only with nobody below (as last seen); above another vehicle, hold
            below = own is not None and not column_clear(own[1], others, s.column_radius_m)
            blind_s = now_s - g.blind_since_s
            if blind_s > (s.blind_hold_s if below else s.blind_window_s):
                return self._cut(g, f"no state for {blind_s:.2f} s: cut")
            fraction = 1.0 if below else s.blind_fraction
            g.vz_hat_m_s = math.nan  # the observer starts again from the next state seen
            return Sent(fraction * hover, self._blind_rates(g, own, now_s), "failsafe", "blind")
        g.blind_since_s = math.nan
        x = own[1]
        floor = self.floors[vehicle]
        if on_floor(x[:3], x[3:6], floor):
            return self._cut(g, f"{LANDED}motors off")
        dt = now_s - g.ref_t_s if math.isfinite(g.ref_t_s) else 0.0
        g.ref_t_s = now_s
        if math.isnan(g.z_ref_m):
            g.z_ref_m = float(x[2])
        if g.xy_ref is None:
            in_column = stacked(x, others, s.column_radius_m)
            dx, dy = self.leave_xy.get(vehicle, (0.0, 0.0)) if in_column else (0.0, 0.0)
            g.xy_ref = (float(x[0]) + dx, float(x[1]) + dy)
        off = math.hypot(g.xy_ref[0] - x[0], g.xy_ref[1] - x[1])
        g.left = g.left or off < s.leave_tolerance_m
        sink = 0.0
        if g.left and column_clear(x, others, s.column_radius_m):
            if s.takeover == "high_level_land":
                return self._hand_over(g, float(x[2]), floor)
            sink = -s.sink_m_s
            # never more than MAX_LEAD_M below the vehicle: no wind-up when it is held up; but
            # never raised either: a vehicle rising above its reference is pulled back down
            lead = min(float(x[2]) - MAX_LEAD_M, g.z_ref_m)
            g.z_ref_m = max(g.z_ref_m + sink * dt, lead, floor - 0.05)
        mass = weight / GRAVITY_M_S2
        if math.isnan(g.vz_hat_m_s) or math.isnan(g.thrust_sent_n):
            g.hold_n, g.vz_hat_m_s, g.thrust_felt_n = hover, float(x[5]), hover
        elif dt > 0.0:
            g.thrust_felt_n += (g.thrust_sent_n - g.thrust_felt_n) * min(dt / s.thrust_lag_s, 1.0)
            g.hold_n, g.vz_hat_m_s = observe_hold(g.hold_n, g.vz_hat_m_s, x, g.thrust_felt_n,
                                                  mass, dt, s.observer_rad_s)  # fmt: skip
        top = s.free_hover_max if free else s.hover_band[1]
        g.hold_n = min(max(g.hold_n, s.hover_band[0] * weight), top * weight)
        lo, hi = s.thrust_band
        bounds = (lo * min(g.hold_n, weight), hi * g.hold_n)
        thrust, rates = guided_command(x, g.z_ref_m, sink, g.hold_n, mass, bounds, s, g.xy_ref)
        g.thrust_sent_n = thrust
        return Sent(thrust, rates, "failsafe", "takeover")

    def _hand_over(self, g: VehicleGuard, z_m: float, floor_m: float) -> Sent:
        s = self.settings
        duration = max((z_m - floor_m) / s.handover_speed_m_s, s.min_handover_s)
        g.latched = "handover"
        g.events.append(
            f"handed to the onboard high-level commander: land from {z_m:.2f} m to "
            f"{floor_m:.2f} m in {duration:.1f} s"
        )
        return Sent(0.0, ZERO_RATES, "failsafe", "handover", (floor_m, duration))
