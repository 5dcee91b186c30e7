"""Pre-arm identity and frame checks (pure): reasons to refuse arming, empty when all is well.

The launcher calls :func:`prearm_reasons` with the newest mocap state of every vehicle
before ``arm`` and refuses to arm while it returns anything.

- **Identity** (:func:`identity_reasons`): each vehicle's rigid body must sit on that
  vehicle's pad (``vehicles.<v>.pad_m``) within ``supervisor.prearm.pad_tolerance_m``. The
  pad ties the vehicle name (and so its radio URI) to the airframe placed there, so a body
  mapped to the wrong vehicle, or a vehicle on the wrong pad, is caught before take-off; a
  world frame that is not z up puts every body off its pad.
- **Frame** (:func:`frame_reasons`): on its pad a vehicle is level, so its body z axis must be
  within ``max_tilt_deg`` of world z (a rigid body defined y up is caught); and where the
  vehicle's onboard yaw is known (the firmware's ``stateEstimate.yaw`` before it is fed
  external poses, read by the link at connection: the estimators start at
  ``kalman.initialYaw``, 0, along the heading the vehicle had at power-on or when the link
  selected the Kalman estimator), the mocap yaw must agree within ``yaw_tolerance_deg``. A
  rigid body whose x axis is not the Crazyflie's forward is caught, and so is a vehicle
  that was not facing world +x then (the lab's convention: on its pad, facing +x).

- **Timing** (:func:`timing_reasons`): on the pads, in ``arm``, every controller process
  solves the take-off's first tick at its rate and drops the result
  (groundstation.loop.vehicle_loop, ``rehearse``), so the machine carries there what it will
  carry in the air. Over the last ``timing_window_s`` no vehicle's controller may be late on
  more than ``late_tick_max_fraction`` of the ticks due at its command rate: a machine that cannot
  keep the rates on the pads would fly the formation on old states and late commands, and a
  tight stack does not survive that (docs/runtime.md, "The main job"). The launcher holds
  ``arm`` (zero thrust) until the rates are kept, at most ``timing_wait_s`` more (a machine
  busy with the graph's start settles), then ends the flight on the ground. ``timing_check
  = false`` skips it (the process tests: their subject is not the machine).

Positions world frame [m]; quaternions ``[qx, qy, qz, qw]``; yaw about world z [rad].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from groundstation.config.tables import PrearmLimits
from groundstation.messages import VehicleState
from groundstation.safety.memory import tilt_deg
from groundstation.safety.rules_team import late_fraction


def yaw_rad(q_xyzw: Sequence[float]) -> float:
    """Yaw (rotation about world z, ZYX convention) of a quaternion [qx, qy, qz, qw] [rad]."""
    x, y, z, w = q_xyzw
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _where(p: Sequence[float]) -> str:
    return "[" + ", ".join(f"{c:.2f}" for c in p) + "]"


def identity_reasons(
    limits: PrearmLimits,
    pads: Mapping[str, Sequence[float]],
    states: Mapping[str, VehicleState | None],
) -> list[str]:
    """Each vehicle's body on its own pad (``pads``: vehicle -> pad, world m)."""
    out = []
    for v, pad in pads.items():
        s = states.get(v)
        if s is None or not s.valid:
            out.append(
                f"{v}: not seen by mocap (is its rigid body tracked, and named as "
                f"vehicles.{v}.mocap_body?)"
            )
            continue
        off = math.dist(s.position_m, pad)
        if off <= limits.pad_tolerance_m:
            continue
        other = next(
            (
                o
                for o, p in pads.items()
                if o != v and math.dist(s.position_m, p) <= limits.pad_tolerance_m
            ),
            None,
        )
        hint = (
            f"it is on {other}'s pad: are the mocap bodies or radio URIs of {v} and {other} "
            "swapped?"
            if other
            else "is the vehicle on its pad, and the mocap world frame z up?"
        )
        out.append(
            f"{v}: mocap body at {_where(s.position_m)} is {off:.2f} m from its pad "
            f"{_where(pad)} (tolerance {limits.pad_tolerance_m:g} m); {hint}"
        )
    return out


def frame_reasons(
    limits: PrearmLimits,
    states: Mapping[str, VehicleState | None],
    onboard_yaw_rad: Mapping[str, float] | None = None,
) -> list[str]:
    """Body z up on the pad; mocap yaw against the onboard yaw where that is known."""
    out = []
    for v, s in states.items():
        if s is None or not s.valid:
            continue
        tilt = tilt_deg(s.quaternion_xyzw)
        if tilt > limits.max_tilt_deg:
            out.append(
                f"{v}: mocap body z is {tilt:.0f} deg from world z on the pad (limit "
                f"{limits.max_tilt_deg:g}); is the rigid body defined z up?"
            )
        onboard = (onboard_yaw_rad or {}).get(v)
        if onboard is None or math.isnan(onboard):
            continue
        mocap = yaw_rad(s.quaternion_xyzw)
        diff = math.degrees(math.remainder(mocap - onboard, 2.0 * math.pi))
        if abs(diff) > limits.yaw_tolerance_deg:
            out.append(
                f"{v}: mocap yaw {math.degrees(mocap):.0f} deg but onboard yaw "
                f"{math.degrees(onboard):.0f} deg ({diff:+.0f}, limit "
                f"{limits.yaw_tolerance_deg:g}); is the rigid body's x axis the "
                "Crazyflie's forward, and was the vehicle powered on facing world +x?"
            )
    return out


def prearm_reasons(
    limits: PrearmLimits,
    pads: Mapping[str, Sequence[float]],
    states: Mapping[str, VehicleState | None],
    onboard_yaw_rad: Mapping[str, float] | None = None,
) -> list[str]:
    """Every reason to refuse arming (empty: arm)."""
    seen = {v: states.get(v) for v in pads}
    return identity_reasons(limits, pads, seen) + frame_reasons(limits, seen, onboard_yaw_rad)


@dataclass(frozen=True)
class TimingCheck:
    """The take-off timing check: ``late`` vehicle -> (late fraction, command rate [Hz]) of
    the controllers over their bound; ``unmeasured`` the vehicles without a window yet."""

    late: Mapping[str, tuple[float, float]]
    unmeasured: tuple[str, ...]

    @property
    def kept(self) -> bool:
        """Every controller measured and within its bound: take off."""
        return not self.late and not self.unmeasured

    def late_lines(self) -> list[str]:
        """One line per vehicle whose controller is late."""
        return [f"{v}: {f:.0%} of its {rate:g} Hz ticks late" for v, (f, rate) in self.late.items()]

    def reasons(self) -> list[str]:
        """One line per vehicle that holds the take-off."""
        waiting = [f"{v}: its controller's timing not measured yet" for v in self.unmeasured]
        return self.late_lines() + waiting


def timing_check(
    limits: PrearmLimits,
    rates_hz: Mapping[str, float],
    late: Mapping[str, Sequence[tuple[float, int]]],
) -> TimingCheck:
    """Each vehicle's controller keeping its rate on the pads: ``late`` holds, per vehicle,
    (t_s, cumulative late ticks) samples of its controller's rehearsal, oldest first, over at
    least ``limits.timing_window_s``; ``rates_hz`` its command rate [Hz]."""
    over, unmeasured = {}, []
    for v, rate in rates_hz.items():
        samples = tuple(late.get(v, ()))
        short = not samples or samples[-1][0] - samples[0][0] < 0.9 * limits.timing_window_s
        fraction = math.nan if short else late_fraction(samples, rate)
        if math.isnan(fraction):  # too short a window, too few ticks due, or a restarted count
            unmeasured.append(v)
        elif fraction > limits.late_tick_max_fraction:
            over[v] = (fraction, rate)
    return TimingCheck(over, tuple(unmeasured))


def timing_reasons(limits, rates_hz, late) -> list[str]:
    """:func:`timing_check` as lines (empty: take off)."""
    return timing_check(limits, rates_hz, late).reasons()
