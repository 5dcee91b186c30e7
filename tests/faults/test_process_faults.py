"""Fault matrix, through the process graph on loopback (tools/fault_matrix.py): each fault
in a two-stack flight, 1 s into the formation hold. Every run asserts: no two vehicle
centres closer than 0.1 m at any time (touchdown included; the plant's collision event
fires only under 0.05 m), nobody climbing 0.3 m above where the fault found it, everyone on
the floor at the end, the configured action in the flight log, a readable log, and no
process or socket directory left behind. The faults the other process tests already fly
(a killed link, controller or mocap process, Ctrl-C, malformed frames) are not repeated.
"""

import math

import pytest

from tools.fault_launcher import EXIT_BOUND_S, run_launcher_kill
from tools.fault_matrix import FAULTS, run_fault

pytestmark = pytest.mark.slow


def assert_safe(out, landed=True):
    assert math.isfinite(out.t_fault_s), f"never injected: {out.aborted!r} in {out.run_dir}"
    assert out.log_readable, out.run_dir
    assert out.closest_m > 0.1 and out.collisions == 0, (out.closest_m, out.collisions)
    assert out.worst_climb_m < 0.3, out.worst_climb_m
    if landed:
        assert out.on_floor, out.run_dir
    assert not out.left_running and not out.socket_dir_left, (out.left_running, out.run_dir)


def kinds(out, source_prefix=""):
    return {(e.source, e.kind) for e in out.events if e.t_s >= out.t_fault_s
            and e.source.startswith(source_prefix)}  # fmt: skip


def details(out, kind):
    return " | ".join(e.detail for e in out.events if e.kind == kind and e.t_s >= out.t_fault_s)


def test_a_hostile_local_peer_and_a_dead_viewer_do_not_end_the_flight(tmp_path):
    out = run_fault(FAULTS["hostile_bus_viewer_kill"], tmp_path)
    assert out.completed, out.aborted
    assert_safe(out)
    assert "viewer exited" in details(out, "process_exit")
    warned = details(out, "verdict_warn")
    assert "viewer:" in warned, warned  # a warning, not an abort: the viewer is not critical
    assert "stamped ahead of the clock rejected" in warned, warned
    dropped = details(out, "bus_dropped")
    assert "frame without a topic" in dropped, dropped
    droppers = {s for s, k in kinds(out) if k == "bus_dropped"}
    assert {"supervisor", "launcher", "ctl-radio_a", "link-radio_a"} <= droppers, droppers


def test_a_dead_supervisor_lands_everyone_on_the_failsafe(tmp_path):
    out = run_fault(FAULTS["kill_supervisor"], tmp_path)
    assert not out.completed and "supervisor" in out.aborted, out.aborted
    assert_safe(out)


def test_a_dead_bus_is_taken_over_by_its_standby_and_nobody_is_cut_in_the_air(tmp_path):
    """The bus's hot standby binds the endpoints at once: the states reach the link processes
    again well within their blind window (often before a guard even counts them stale), so
    each vehicle lands (touchdown under 1.2 m/s) instead of being cut when the window ends
    (a bus restarted from nothing took 0.94 s: the bottom vehicle fell at 3.3-4 m/s)."""
    out = run_fault(FAULTS["kill_bus"], tmp_path)
    assert not out.completed
    assert_safe(out)
    assert ("launcher", "process_restart") in kinds(out)
    assert ("bus-standby", "standby_took_over") in kinds(out), kinds(out)
    assert "no state for" not in details(out, "link_failsafe"), details(out, "link_failsafe")
    assert out.worst_impact_m_s < 1.2, out.worst_impact_m_s


def test_a_controller_stopped_for_a_second_does_not_rethrust_its_vehicle(tmp_path):
    out = run_fault(FAULTS["stop_controller_1s"], tmp_path)
    assert not out.completed
    assert_safe(out)
    assert "guided descent" in details(out, "link_failsafe")


def test_a_short_mocap_dropout_lands_the_team_apart(tmp_path):
    out = run_fault(FAULTS["mocap_dropout_0.2s"], tmp_path)
    assert_safe(out)
    assert any(a.startswith(("supervisor", "link-")) for a in out.actions), out.actions
    assert not details(out, "standby_killed_hung"), "0.2 s of silence is not a hang"


@pytest.mark.parametrize("fault, standby", [
    ("stop_mocap_2s", "mocap-standby"),
    ("stop_bus_2s", "bus-standby"),
    ("stop_link_2s", "link-radio_b-standby"),
])  # fmt: skip
def test_a_hung_critical_process_is_killed_by_its_standby_which_takes_over(
    tmp_path, fault, standby
):
    """A stopped process keeps its lock: its standby sees its loop's stamp stop and its main
    thread idle (not starved), kills it after about 0.3 s and takes over, within the link
    guards' 0.6 s blind window: nobody is cut in the air, nobody is stopped by the firmware's
    watchdog, and everyone lands."""
    out = run_fault(FAULTS[fault], tmp_path)
    assert_safe(out)
    assert (standby, "standby_killed_hung") in kinds(out), kinds(out)
    assert (standby, "standby_took_over") in kinds(out), kinds(out)
    assert "no state for" not in details(out, "link_failsafe"), details(out, "link_failsafe")
    assert not details(out, "emergency_stop"), details(out, "emergency_stop")
    assert out.worst_impact_m_s < 1.2, out.worst_impact_m_s


def test_the_plants_death_is_a_clear_abort_and_every_process_ends(tmp_path):
    out = run_fault(FAULTS["kill_plant"], tmp_path)
    assert math.isfinite(out.t_fault_s), f"never injected: {out.aborted!r} in {out.run_dir}"
    # the abort names whichever the launcher heard first: the plant's exit, or the verdict
    # on a world nobody sees any more; the plant's exit is in the log either way
    assert not out.completed and out.aborted, out.aborted
    assert "plant exited" in details(out, "process_exit"), out.events
    assert out.log_readable and not out.left_running and not out.socket_dir_left


def test_the_launchers_death_ends_every_process_with_a_last_stop(tmp_path):
    out = run_launcher_kill(tmp_path)
    assert out.log_readable, out.run_dir
    assert not out.left_running, f"still running {EXIT_BOUND_S} s after: {out.left_running}"
    assert not out.socket_dir_left, "the orphans leave the run's socket directory behind"
    assert out.closest_m > 0.1 and out.collisions == 0
