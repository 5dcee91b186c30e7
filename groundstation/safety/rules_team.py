"""Rules on processes, radio links, batteries and controllers.

Pure functions of (settings, team, memory, t_s) -> [Finding]; ``t_s`` the supervisor's clock
[s]. Link limits are Crazyswarm2's (crazyflie/config/server.yaml ``warnings.communication``:
``max_unicast_latency`` 10 ms, ``min_unicast_ack_rate`` 0.9); battery limits apply to the
load-compensated open-circuit voltage (memory.remember_link, models/plant/battery.py). The
command-latency limit comes from the controllers' margin, measured in the simulator with
``tools.delay_margin`` (docs/runtime.md, "Latency the controllers tolerate").
"""

from __future__ import annotations

import math
import statistics

from groundstation.safety.actions import LOST, Finding

SOLVES = ("ok", "late", "fallback_plan", "hover")
"""Statuses of a controller step (groundstation/control/mpc.py); other statuses are loop
modes (idle, zero, cut, ...) and say nothing about the solver."""
FAILED = ("fallback_plan",)
"""The solver failed and the shifted previous plan flew (mpc.py STATUS_FAILED)."""
RAN_OUT = "hover"
"""The fallback plan ran out: the vehicle flies a blind hover input (mpc.py STATUS_HOVER)."""
MIN_SOLVES = 5
"""Fewer samples in the window say nothing about a failure fraction."""
MIN_LATENCY_SAMPLES = 5
"""Link timing reports (10 a second) in the window before the command latency is judged."""
DEAD_MIN_UNANSWERED = 10
"""Packets sent without an answer before a silent link counts as dead: a link the ground
sends nothing (a vehicle its onboard commander lands) is quiet, not dead."""


def heartbeats(settings, team, memory, t_s) -> list[Finding]:
    """A process silent for ``heartbeat_timeout_s``, never heard, or reporting ``failed``:
    ``actions.heartbeat`` when it is critical, warn otherwise (the viewer)."""
    out = []
    for name, critical in team.processes.items():
        action = settings.actions.heartbeat if critical else "warn"
        heard = memory.heard_s.get(name)
        if heard is None:
            reason = f"{name}: never heard"
        elif t_s - heard > settings.heartbeat_timeout_s:
            reason = f"{name}: silent for {t_s - heard:.2f} s"
        elif memory.process_state.get(name) == "failed":
            reason = f"{name}: failed"
        else:
            continue
        out.append(Finding("heartbeat" if critical else "heartbeat_minor", action, reason))
    return out


def links(settings, team, memory, t_s) -> list[Finding]:
    """Ack ratio below ``link_min_ack_ratio`` or latency above ``link_max_latency_ms``
    (NaN figures are unknown, not bad: the mock link knows no acks)."""
    action, out = settings.actions.link, []
    for v in team.vehicles:
        s = memory.links.get(v)
        if s is None:
            continue
        if s.ack_ratio < settings.link_min_ack_ratio:
            out.append(
                Finding(
                    "link",
                    action,
                    f"{v}: link ack ratio {s.ack_ratio:.2f} < {settings.link_min_ack_ratio:g}",
                    (v,),
                )
            )
        if s.latency_ms > settings.link_max_latency_ms:
            out.append(
                Finding(
                    "link",
                    action,
                    f"{v}: link latency {s.latency_ms:.1f} ms "
                    f"> {settings.link_max_latency_ms:g} ms",
                    (v,),
                )
            )
    return out


def dead_links(settings, team, memory, t_s) -> list[Finding]:
    """A vehicle whose link is dead, not merely degraded: no packet acknowledged for
    ``link_dead_s`` while at least DEAD_MIN_UNANSWERED were sent since the last answer, or
    the recent ack ratio at or below ``link_dead_ack_ratio`` for ``link_dead_s``. The vehicle
    is lost (a fixed ``cut``: nothing sent to it arrives, the stop is sent in case packets
    resume) and :func:`groundstation.safety.actions.resolve` has its column, above and
    below, evade. Without link health, or with a link that never answered and a NaN ratio (it knows
    no acks), nothing is known: no finding (a silent link process is the heartbeat rule's)."""
    out = []
    for v in team.vehicles:
        s, w = memory.links.get(v), memory.link_watch.get(v)
        if s is None or w is None:
            continue
        unanswered = s.sent - w.sent_at_ack
        silent_s = t_s - w.acked_s  # NaN: it never answered
        low_s = t_s - w.low_since_s
        if silent_s >= settings.link_dead_s and unanswered >= DEAD_MIN_UNANSWERED:
            why = f"no packet acknowledged for {silent_s:.2f} s ({unanswered} sent)"
        elif low_s >= settings.link_dead_s:
            why = (f"ack ratio {s.ack_ratio:.2f} <= {settings.link_dead_ack_ratio:g} "
                   f"for {low_s:.2f} s")  # fmt: skip
        else:
            continue
        out.append(Finding(LOST, "cut", f"{v}: link dead ({why}): lost", (v,)))
    return out


def batteries(settings, team, memory, t_s) -> list[Finding]:
    """Open-circuit estimate below ``critical_v`` (else ``warn_v``) for ``persist_s``."""
    limits, acts, out = settings.battery, settings.actions, []
    for v in team.vehicles:
        b = memory.battery.get(v)
        if b is None:
            continue
        what = f"battery {b.ocv_v:.2f} V at rest ({b.measured_v:.2f} V under load)"
        if t_s - b.below_critical_since_s >= limits.persist_s:
            out.append(
                Finding(
                    "battery_critical",
                    acts.battery_critical,
                    f"{v}: {what} < {limits.critical_v:g} V",
                    (v,),
                )
            )
        elif t_s - b.below_warn_since_s >= limits.persist_s:
            out.append(
                Finding(
                    "battery_warn", acts.battery_warn, f"{v}: {what} < {limits.warn_v:g} V", (v,)
                )
            )
    return out


def controllers(settings, team, memory, t_s) -> list[Finding]:
    """Over ``controller_window_s``: solver failures above ``solver_fail_max_fraction`` or a
    plan that ran out (``actions.controller_failure``); late ticks above
    ``late_tick_max_fraction`` of the ticks due at the vehicle's command rate
    (``actions.controller_late``)."""
    acts, out = settings.actions, []
    for v in team.vehicles:
        c = memory.controllers.get(v)
        if c is None:
            continue
        solves = [s for _, s in c.statuses if s in SOLVES or "nan" in s.lower()]
        failed = [s for s in solves if s in FAILED or "nan" in s.lower()]
        if RAN_OUT in solves:
            out.append(
                Finding(
                    "controller_failure",
                    acts.controller_failure,
                    f"{v}: controller plan ran out (blind hover)",
                    (v,),
                )
            )
        elif len(solves) >= MIN_SOLVES and len(failed) > settings.solver_fail_max_fraction * len(
            solves
        ):
            out.append(
                Finding(
                    "controller_failure",
                    acts.controller_failure,
                    f"{v}: {len(failed)} of {len(solves)} controller steps failed",
                    (v,),
                )
            )
        fraction = late_fraction(c.late, team.command_rate_hz.get(v, math.nan))
        if fraction > settings.late_tick_max_fraction:
            out.append(
                Finding(
                    "controller_late",
                    acts.controller_late,
                    f"{v}: {fraction:.0%} of the controller ticks late",
                    (v,),
                )
            )
    return out


def command_latency(settings, team, memory, t_s) -> list[Finding]:
    """A vehicle whose commands reach its firmware later than its controller tolerates
    (``actions.command_latency``). The latency from the controller's tick to the firmware is
    estimated as the median, over ``controller_window_s``, of the link process's time from the
    tick to the radio driver (memory.remember_to_radio) plus half of cflib's round-trip
    latency (its 95th percentile, LinkStats.latency_ms; unknown on a link without pings: 0).
    The controller predicts its state over the ``actuation_delay_s`` it models (4 ms by
    default). In the simulated two-stack (tools.delay_margin) the RMSE stays within 2x of its
    4 ms figure up to 15 ms, the stack oscillates vertically from 30 ms and flies off at
    60 ms; ``command_latency_max_ms`` (30 ms) lands the vehicle at the oscillation's onset.
    Under it the radio link rule warns from 10 ms; two vehicles sharing a Crazyradio at
    200 Hz fly cleanly at about 16 ms (cflib's round trip 21-26 ms)."""
    out, limit = [], settings.command_latency_max_ms
    for v in team.vehicles:
        recent = [
            ms for t, ms in memory.to_radio_ms.get(v, ()) if t >= t_s - settings.controller_window_s
        ]
        if len(recent) < MIN_LATENCY_SAMPLES:
            continue
        ground = statistics.median(recent)
        link = memory.links.get(v)
        rtt = link.latency_ms if link is not None and math.isfinite(link.latency_ms) else 0.0
        if ground + rtt / 2.0 > limit:
            out.append(
                Finding(
                    "command_latency",
                    settings.actions.command_latency,
                    f"{v}: command latency about {ground + rtt / 2.0:.1f} ms (tick to radio "
                    f"{ground:.1f} ms, half the link's {rtt:.1f} ms round trip) "
                    f"> {limit:g} ms (supervisor.command_latency_max_ms)",
                    (v,),
                )
            )
    return out


def late_fraction(late: tuple[tuple[float, int], ...], rate_hz: float) -> float:
    """Late ticks per tick due between the oldest and newest sample (NaN: too little)."""
    if len(late) < 2 or not rate_hz > 0.0:
        return math.nan
    (t0, n0), (t1, n1) = late[0], late[-1]
    due = (t1 - t0) * rate_hz
    return (n1 - n0) / due if due >= 1.0 and n1 >= n0 else math.nan
