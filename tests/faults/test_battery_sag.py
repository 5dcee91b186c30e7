"""Fault matrix, in process: a battery sagging through warn and critical over a flight.

The plant's battery (models.plant.battery through the firmware's ``pm.vbat`` log,
models.plant.firmware_log) starts near its warning level, the bottom vehicle of a stack at 1.6 x
hover thrust, the top one at hover; the supervisor's pure rules read the logged voltage and
the commanded thrust (what the link process publishes in LinkStats). Each vehicle warns once
its open-circuit voltage is under 3.8 V and lands under 3.7 V, not earlier: the bottom
vehicle's loaded voltage is under 3.7 V long before that."""

import numpy as np

from groundstation.messages import LinkStats
from groundstation.safety import rules
from models.plant import battery
from models.plant.firmware_log import FirmwareLog
from models.plant.layout import Z
from models.plant.settings import FirmwareSettings
from tests.unit.test_rules import SUP, fresh, healthy, judge

HOVER_N = 0.034 * 9.81
THRUST = {"cf1": HOVER_N, "cf3": 1.6 * HOVER_N}  # cf2 sits on its pad, motors off
ROW = {"cf1": 0, "cf2": 1, "cf3": 2}
STEP_S = 0.1


def row(thrust_n: float) -> np.ndarray:
    z = np.zeros(Z.width)
    z[Z["x"]][9] = 1.0
    z[Z["motor_n"]] = thrust_n / 4.0
    return z


def fly_until_landed(seconds: float = 120.0):
    """The supervisor's actions per vehicle over time, with each vehicle's true open-circuit
    and logged (loaded) voltage."""
    fw = FirmwareSettings(battery_v=3.85)  # a 250 mAh pack at about a quarter of its charge
    log = FirmwareLog(3, fw)
    mem, out = healthy(0.0), []
    for k in range(int(seconds / STEP_S)):
        t = k * STEP_S
        mem = fresh(mem, t)
        volts = {}
        for v, thrust in THRUST.items():
            vbat = log.values(row(thrust), ROW[v], t)["pm.vbat"]
            ocv = battery.open_circuit_v(log.batteries[ROW[v]].soc, log.battery_params)
            volts[v] = (ocv, vbat)
            stats = LinkStats(t_s=t, seq=k, radio="r", vehicle=v, sent=k, acked=k, lost=0,
                              latency_ms=1.0, battery_v=vbat, thrust_n=thrust)  # fmt: skip
            mem = rules.remember_link(mem, stats, t, SUP)
        verdict = judge(mem, t)
        out.append((t, {v: verdict.action_for(v) for v in THRUST}, volts))
        if all(a == "land" for a in out[-1][1].values()):
            break
    return out


def first(trace, vehicle, action):
    """When the supervisor first gave ``vehicle`` ``action``."""
    return next(t for t, acts, _ in trace if acts[vehicle] == action)


def crossed(trace, vehicle, limit_v, loaded=False):
    """When the vehicle's open-circuit (or loaded) voltage first fell under ``limit_v``."""
    return next(t for t, _, volts in trace if volts[vehicle][1 if loaded else 0] < limit_v)


def test_a_sagging_battery_warns_then_lands_each_vehicle_at_its_open_circuit_voltage():
    trace = fly_until_landed()
    limits = SUP.battery
    for v in THRUST:
        # each action persist_s after the true open-circuit voltage crossed its limit: the
        # load-compensated estimate is the true voltage, neither early nor late
        for action, limit_v in (("warn", limits.warn_v), ("land", limits.critical_v)):
            delay = first(trace, v, action) - crossed(trace, v, limit_v)
            assert limits.persist_s - STEP_S <= delay <= limits.persist_s + 2 * STEP_S, (v, action)
    # the bottom vehicle measured under the critical level long before it was warned
    assert crossed(trace, "cf3", limits.critical_v, loaded=True) < first(trace, "cf3", "warn") - 5
    assert first(trace, "cf3", "land") < first(trace, "cf1", "land")  # it drains faster
