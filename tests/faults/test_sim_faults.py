"""Fault matrix in the in-process simulation: the faults that need no processes, injected at
the edges the real ones hit (groundstation.sim_faults: mocap frames, radio links, controller
steps, the plant) into the supervised simulation (groundstation.sim_safety: the supervisor's
rules, the launcher's sequence, the link guards, the emergency-stop watchdog notifications).

The two-stack of the process tests (tests/processes/configs/kill_istack.toml: cf1 0.3 m above
cf3, 200 Hz), each fault 1 s into the formation hold. Every flight asserts from its log
(models.flightlog.outcome, plant truth): no two vehicle centres closer than 0.1 m (the
plant's collision event fires only under 0.05 m) and no collision event, nobody more than
0.3 m above its height at the fault, everyone on the floor at the end, and a touchdown no
faster than IMPACT_M_S for every vehicle not cut in the air; then which vehicles were acted
on, and how.
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from groundstation.config import load_config
from groundstation.loop.link_guard import HANDED_BACK
from groundstation.sim import simulate
from groundstation.sim_faults import Fault
from models.flightlog import outcome, read_flight_log

pytestmark = pytest.mark.slow  # a few seconds per flight

CONFIG = Path(__file__).parents[1] / "processes" / "configs" / "kill_istack.toml"
T_FAULT_S = 4.5
"""1 s into the formation hold: connect (one verdict period), arm 0.5 s, take-off 3 s."""
IMPACT_M_S = 1.2
"""A landing ends with the motors cut within 5 cm of the floor (the loop's and the guard's
on_floor): sqrt(2 g 0.05) = 0.99 m/s, plus the guided sink speed, 0.25 m/s; a vehicle cut in
the air falls at 3-4 m/s from the stack's heights."""


@dataclass
class Flight:
    tracks: dict
    events: list
    floors: dict

    def kinds(self, kind, source="", after_s=T_FAULT_S):
        return [e for e in self.events
                if e.kind == kind and e.source.startswith(source) and e.t_s >= after_s]  # fmt: skip

    def details(self, kind, source=""):
        return " | ".join(e.detail for e in self.kinds(kind, source))

    def cut_in_air(self) -> set[str]:
        """Vehicles cut more than 0.1 m above their floor (a landing's own cut is not one)."""
        out = set()
        for e in self.kinds("vehicle_cut"):
            if outcome.heights_at(self.tracks, e.t_s)[e.vehicle] > self.floors[e.vehicle] + 0.1:
                out.add(e.vehicle)
        return out

    def reasons(self) -> str:
        """Every verdict change's reasons and actions after the fault."""
        return " | ".join(e.detail for e in self.events
                          if e.kind.startswith("verdict_") and e.t_s >= T_FAULT_S)  # fmt: skip

    def phases(self):
        return [e.detail.split(":")[0] for e in self.events if e.kind == "phase"]


def fly(tmp_path, *faults) -> Flight:
    cfg = load_config(CONFIG)
    simulate(cfg, seed=1, log_dir=tmp_path, faults=faults, supervise=True)
    log = read_flight_log(tmp_path)
    floors = {v: cfg.vehicles[v].pad_m[2] for v in cfg.vehicle_names}
    flight = Flight(outcome.truth(log), log.events(), floors)
    hold = next(e.t_s for e in flight.events if "-> formation_hold" in e.detail)
    assert hold < T_FAULT_S - 0.5 < T_FAULT_S < hold + 4.0, hold  # the fault hits the hold
    return flight


def assert_safe(flight: Flight, hard=frozenset(), lost=frozenset()):
    """The fault matrix's outcome; ``hard``: vehicles allowed a fall (cut in the air);
    ``lost``: vehicles the ground cannot command (a dead link: the firmware flies them until
    its watchdogs stop them), allowed a climb too."""
    tracks = flight.tracks
    assert outcome.closest_approach(tracks) > 0.1, outcome.closest_approach(tracks)
    assert not flight.kinds("collision", after_s=0.0)
    commanded = {v: t for v, t in tracks.items() if v not in lost}
    assert outcome.worst_climb(commanded, T_FAULT_S) < 0.3, outcome.highest_after(
        tracks, T_FAULT_S
    )
    assert outcome.on_the_floor(tracks, flight.floors), outcome.final_heights(tracks)
    soft = {v: t for v, t in tracks.items() if v not in hard}
    assert outcome.worst_impact_speed(soft, flight.floors) < IMPACT_M_S
    assert flight.cut_in_air() <= set(hard), flight.cut_in_air()
    assert flight.phases()[-1] == "disarm -> done"


def test_the_supervised_simulation_flies_the_flight_without_acting(tmp_path):
    flight = fly(tmp_path)
    assert_safe(flight)
    assert flight.phases() == ["connect -> arm", "arm -> takeoff", "takeoff -> formation_hold",
                               "formation_hold -> trajectory", "trajectory -> land",
                               "land -> disarm", "disarm -> done"]  # fmt: skip
    assert not flight.kinds("link_failsafe", after_s=0.0)
    assert [e.kind for e in flight.kinds("verdict_ok", after_s=0.0)] == ["verdict_ok"]


def test_a_short_mocap_dropout_descends_blind_then_lands_the_team_apart(tmp_path):
    flight = fly(tmp_path, Fault("mocap_dropout", T_FAULT_S, 0.2))
    assert_safe(flight)
    staleness = flight.details("verdict_land", "supervisor")
    assert "cf1: no valid mocap" in staleness and "cf3: no valid mocap" in staleness
    assert "formation_hold -> abort" in flight.phases()
    blind = {e.vehicle for e in flight.kinds("link_failsafe") if "blind" in e.detail}
    assert blind == {"cf1", "cf3"}


def test_a_2s_mocap_dropout_cuts_only_the_vehicle_with_nobody_under_it(tmp_path):
    """Blind for 2 s: the bottom vehicle sinks for the blind window, then is cut (it falls
    from 0.7 m); the top one, still above it as last seen, holds on instead of being cut
    onto it, and lands guided once mocap is back."""
    flight = fly(tmp_path, Fault("mocap_dropout", T_FAULT_S, 2.0))
    assert_safe(flight, hard={"cf3"})
    assert flight.cut_in_air() == {"cf3"}
    assert "no state for 0.60 s: cut" in flight.details("link_failsafe", "link-radio_b")
    assert "landed: motors off" in flight.details("link_failsafe", "link-radio_a")


@pytest.mark.parametrize("vehicle", ["cf1", "cf3"])
def test_one_body_occluded_for_1s(tmp_path, vehicle):
    """The occluded vehicle flies blind; the top one holds above the other until it is seen
    again and lands guided; the bottom one, nobody under it, is cut after the blind window.
    The team lands on the staleness rule."""
    flight = fly(tmp_path, Fault("occlusion", T_FAULT_S, 1.0, vehicle))
    hard = {"cf3"} if vehicle == "cf3" else set()
    assert_safe(flight, hard=hard)
    assert flight.cut_in_air() == hard
    assert f"{vehicle}: no valid mocap" in flight.details("verdict_land", "supervisor")
    assert {e.vehicle for e in flight.kinds("link_failsafe") if "blind" in e.detail} == {vehicle}
    assert f"{vehicle}: occluded in" in flight.reasons()


def test_20_percent_packet_loss_on_one_vehicle_warns_about_it_alone(tmp_path):
    flight = fly(tmp_path, Fault("packet_loss", T_FAULT_S, 2.0, "cf3", 0.2))
    assert_safe(flight)
    warned = flight.details("verdict_warn", "supervisor")
    assert "cf3: link ack ratio" in warned and "cf1:" not in warned
    assert "abort" not in " ".join(flight.phases())  # a warning: the flight goes on
    assert not flight.kinds("link_failsafe")
    assert "link dead" not in flight.reasons() and not flight.kinds("vehicle_cut")


@pytest.mark.parametrize(("dead", "healthy", "where"), [("cf3", "cf1", "above"),
                                                        ("cf1", "cf3", "below")])  # fmt: skip
def test_a_dead_link_loses_its_vehicle_and_the_other_leaves_its_column_at_once(
    tmp_path, dead, healthy, where
):
    """Every packet to one vehicle lost from the fault on: the firmware holds its last
    setpoint (levelled after 0.5 s) until its emergency-stop watchdog stops it, about 0.8 s
    after the fault. The bottom vehicle, holding 1.6 x its weight under the other's
    downwash, climbs 0.6 m through the top one's height; the top one falls through the
    bottom one's. The dead-link rule loses the vehicle (cut, latched: the stop goes out in
    case packets resume) within link_dead_s + one LinkStats period, and the other one, in
    its column, evades: it leaves the column at the evasion speed, then lands guided."""
    flight = fly(tmp_path, Fault("packet_loss", T_FAULT_S, 100.0, dead, 1.0))
    assert_safe(flight, hard={dead}, lost={dead})
    cut = [e for e in flight.kinds("vehicle_cut", "supervisor") if e.vehicle == dead]
    assert cut and f"{dead}: link dead" in cut[0].detail, flight.reasons()
    assert cut[0].t_s - T_FAULT_S < 0.35  # link_dead_s 0.2, LinkStats every 0.1 s
    assert f"{healthy}: {where} lost {dead} (its column)" in flight.reasons()
    assert f"[{healthy} evade" in flight.reasons() or f"{healthy} evade]" in flight.reasons()
    assert "formation_hold -> abort" in flight.phases()
    t, x = flight.tracks[healthy]
    assert outcome.worst_climb({healthy: (t, x)}, T_FAULT_S) < 0.1
    moved = abs(x[t <= cut[0].t_s + 0.6, 1][-1] - x[t <= cut[0].t_s, 1][-1])
    assert moved > 0.15, moved  # sideways out of the column within 0.6 s of the verdict
    assert outcome.worst_impact_speed({healthy: (t, x)}, flight.floors) < IMPACT_M_S


def test_a_controller_returning_nan_lands_the_team(tmp_path):
    """0.5 s of steps on a NaN state: the solver falls back on its plan, the supervisor's
    controller rule lands cf1 (and with it the team), the controller is back for the
    landing."""
    flight = fly(tmp_path, Fault("nan", T_FAULT_S, 0.5, "cf1"))
    assert_safe(flight)
    landed = flight.kinds("verdict_land", "supervisor")
    assert landed and "cf1: " in landed[0].detail and "controller" in landed[0].detail
    assert "[cf1 land, cf3 ok]" in landed[0].detail  # the rule's action is for cf1 alone
    assert "formation_hold -> abort" in flight.phases()


def test_a_stopped_controller_s_vehicle_is_landed_by_its_link_guard_without_a_climb(tmp_path):
    """cf3's controller sends nothing for 1 s (a SIGSTOPped controller process): its link
    guard takes cf3 over after takeover_s, moves it out of cf1's column and lands it; the
    holding thrust it was left (1.35 x its weight, under cf1's downwash) is observed down as
    the downwash goes, so cf3 rises less than 0.16 m (the held thrust lifted it 0.22-0.26 m).
    The takeover is latched: the controller that resumes never flies cf3 again. The
    simulation has no heartbeats: the supervisor does not see the stall, cf1 flies on."""
    flight = fly(tmp_path, Fault("stall", T_FAULT_S, 1.0, "cf3"))
    assert_safe(flight)
    taken = [e for e in flight.kinds("link_failsafe", "link-radio_b") if e.vehicle == "cf3"]
    assert taken and "controller silent" in taken[0].detail
    assert 0.09 <= taken[0].t_s - T_FAULT_S < 0.12
    t, x = flight.tracks["cf3"]
    assert outcome.worst_climb({"cf3": (t, x)}, T_FAULT_S) < 0.16
    log = read_flight_log(tmp_path)
    tc, _ = log.commands("cf3")
    status = log.command_status("cf3")
    resumed = (tc > T_FAULT_S + 1.0) & (tc < T_FAULT_S + 2.0)
    assert resumed.any() and set(status[resumed]) == {"failsafe"}, "latched"
    assert not flight.cut_in_air()


def test_a_solver_overrunning_its_deadline_for_half_a_second_warns(tmp_path):
    flight = fly(tmp_path, Fault("overrun", T_FAULT_S, 0.5, "cf3", 3.0))
    assert_safe(flight)
    warned = flight.details("verdict_warn", "supervisor")
    assert "cf3: " in warned and "controller ticks late" in warned and "cf1:" not in warned
    assert "abort" not in " ".join(flight.phases())


def test_a_pose_glitch_is_gated_and_counted_and_only_its_vehicle_acted_on(tmp_path):
    """A 0.5 m jump of cf1's pose for 50 ms (6 frames): no Crazyflie flies it, so each pose
    is refused and counted (an outlier warning), and the jumped pose never reaches the
    supervisor (no geofence finding, no staleness: shorter than mocap_stale_s). Its own
    state 50 ms old (OWN_STALE_FACTOR x mocap_stale_s), cf1's loop stops solving and its
    link guard takes it over (a blind hold: cf3 is under it); the state back within the
    guard's stale_resume_s, the guard hands cf1 back to its controller, which flies it back
    in its slot and on through the whole flight, as cf3 does.
    A jump held for 1 s: the next test."""
    flight = fly(tmp_path, Fault("pose_jump", T_FAULT_S, 0.05, "cf1", 0.5))
    assert_safe(flight)
    assert "cf1: 6 mocap poses rejected" in flight.details("verdict_warn", "supervisor")
    assert "abort" not in " ".join(flight.phases())
    assert "geofence" not in flight.reasons() and "no valid mocap" not in flight.reasons()
    guarded = flight.kinds("link_failsafe")
    assert {e.vehicle for e in guarded} == {"cf1"}, guarded
    told = flight.details("link_failsafe", "link-radio_a")
    assert "controller has no state" in told and HANDED_BACK in told, told
    assert "landed" not in told, "cf1 is not landed: it flies on"
    t1, x1 = flight.tracks["cf1"]
    before = x1[t1 <= T_FAULT_S - 0.05, :3][-1]
    after = x1[t1 <= T_FAULT_S + 1.0, :3][-1]  # still in the hold
    assert np.linalg.norm(after - before) < 0.05, (before, after)
    assert flight.phases()[-1] == "disarm -> done"


def test_a_pose_jump_held_for_1s_is_never_flown_on(tmp_path):
    """0.5 m up for 1 s: flyable by the gate's growing envelope after 0.16 s (0.5 x 40 m/s^2
    x t^2), which once flew cf1 on a pose 0.5 m too high (climbs of 0.72 m). Now every jumped
    pose is refused (they fit the refused poses' own track better than the estimate): cf1 is
    unseen, the staleness rule lands the team, cf1's link guard holds it blind above cf3 and
    lands it guided once its true pose is back; nobody is cut in the air."""
    flight = fly(tmp_path, Fault("pose_jump", T_FAULT_S, 1.0, "cf1", 0.5))
    assert_safe(flight)
    log = read_flight_log(tmp_path)
    t, _ = log.states("cf1", "mocap")
    during = (t >= T_FAULT_S) & (t < T_FAULT_S + 1.0)
    assert not during.any(), t[during]  # not one jumped pose accepted
    assert (t >= T_FAULT_S + 1.0).any()  # the true pose taken back
    assert "cf1: no valid mocap" in flight.details("verdict_land", "supervisor")
    assert "formation_hold -> abort" in flight.phases()
    assert "landed: motors off" in flight.details("link_failsafe", "link-radio_a")


@pytest.mark.parametrize("vehicle, radio", [("cf1", "radio_a"), ("cf3", "radio_b")])
def test_a_tumble_faster_than_the_gyro_cuts_that_vehicle_alone_for_good(tmp_path, vehicle, radio):
    """0.01 N m for 0.15 s: the vehicle turns faster than the flip gate's 35 rad/s, so its
    poses are refused as flips (never an accepted tilt the tumble rule would see); refused
    flips for 0.1 s are a tumble: the supervisor cuts it alone within 0.4 s of the fault and
    it never lifts off again (it fell 4 m/s; cf1 falls past cf3). The other lands guided."""
    flight = fly(tmp_path, Fault("tumble", T_FAULT_S, 0.15, vehicle, 0.01))
    assert_safe(flight, hard={vehicle})
    cuts = flight.kinds("vehicle_cut", "supervisor")
    assert {e.vehicle for e in cuts} == {vehicle}, cuts
    assert "tumbling" in cuts[0].detail and cuts[0].t_s - T_FAULT_S < 0.4, cuts[0]
    assert flight.cut_in_air() == {vehicle}
    t, x = flight.tracks[vehicle]
    down = next(e.t_s for e in flight.kinds("below_floor", "plant") if e.vehicle == vehicle)
    assert x[t > down + 0.05, 2].max() < flight.floors[vehicle] + 0.03  # no lift-off again
    assert flight.phases()[-1] == "disarm -> done"


def test_a_swapped_pair_of_bodies_is_never_flown_on(tmp_path):
    """cf1's body reported at cf3 and the other way round for 1 s: both refused for the whole
    swap (never reacquired as a fresh track, which made cf1 climb 0.5-0.7 m), so both fly
    blind: cf3, nobody under it, is cut after the blind window; cf1 holds, then lands."""
    flight = fly(tmp_path, Fault("swap", T_FAULT_S, 1.0, "cf1", other="cf3"))
    assert_safe(flight, hard={"cf3"})
    assert flight.cut_in_air() == {"cf3"}
    reasons = flight.reasons()
    assert "geofence" not in reasons, reasons
    assert "cf1: no valid mocap" in reasons and "cf3: no valid mocap" in reasons


def test_the_faults_are_checked_when_made():
    with pytest.raises(ValueError, match="kind"):
        Fault("gremlins", 1.0, 1.0, "cf1")
    with pytest.raises(ValueError, match="vehicle"):
        Fault("occlusion", 1.0, 1.0)
    with pytest.raises(ValueError, match="duration"):
        Fault("mocap_dropout", 1.0, 0.0)
    with pytest.raises(ValueError, match="other"):
        Fault("swap", 1.0, 1.0, "cf1")
    with pytest.raises(ValueError, match="finite"):
        Fault("nan", math.inf, 1.0, "cf1")
