"""The dry-run's verdict line: a flight whose vehicles were landed by their link guards is
not "completed", even when the sequence ran to "done"."""

from __future__ import annotations

from pathlib import Path

from groundstation.flight_report import FlightReport, first_failsafes
from groundstation.sequence import Transition
from models.flightlog.reader import LogEvent

STEPS = [
    (1.0, "connect", "arm"), (1.5, "arm", "takeoff"), (5.0, "takeoff", "formation_hold"),
    (8.0, "formation_hold", "land"), (12.0, "land", "disarm"), (12.5, "disarm", "done"),
]  # fmt: skip
NOMINAL = [Transition(t, a, b, "") for t, a, b in STEPS]


def event(t, source, kind, vehicle, detail=""):
    return LogEvent(t, source, vehicle, kind, detail)


def report(failsafes=None, aborted=""):
    return FlightReport(Path("run"), None, NOMINAL, aborted, failsafes=failsafes or {})


def test_a_nominal_flight_completes():
    assert report().completed and report().verdict() == "flight completed"


def test_a_flight_whose_vehicles_failed_safe_is_not_completed():
    events = [
        event(2.0, "link-radio_a", "link_failsafe", "cf1", "controller has no state"),
        event(2.1, "link-radio_a", "link_failsafe", "cf1", "no state: blind descent"),
        event(3.0, "supervisor", "vehicle_cut", "cf3", "tumbling"),
        event(4.0, "link-radio_b", "controller_lost", "", "the controller process disconnected"),
        event(13.0, "link-radio_b", "link_failsafe", "cf2", "after the flight"),
    ]
    found = first_failsafes(events, until_s=12.5)
    assert list(found) == ["cf1", "cf3"]
    assert "controller has no state" in found["cf1"] and found["cf1"].startswith("2.00 s")
    r = report(found)
    assert not r.completed
    assert r.verdict().startswith("flight ENDED WITH FAILSAFES") and "cf3" in r.verdict()
    assert r.text().splitlines()[0] == r.verdict()


def test_a_takeover_its_guard_handed_back_is_no_failsafe():
    events = [
        event(2.0, "link-radio_a", "link_failsafe", "cf1", "controller has no state: ..."),
        event(2.1, "link-radio_a", "link_failsafe", "cf1", "state back after 0.100 s: ..."),
        event(2.0, "link-radio_b", "link_failsafe", "cf2", "controller has no state: ..."),
    ]
    assert list(first_failsafes(events)) == ["cf2"]


def test_an_abort_names_its_reason_and_the_vehicles_that_failed_safe():
    r = report({"cf2": "2.00 s, link-radio_b: controller lost"}, aborted="supervisor verdict land")
    assert r.verdict() == "flight ABORTED: supervisor verdict land"
    assert "  cf2: 2.00 s, link-radio_b: controller lost" in r.text().splitlines()


def test_a_sequence_that_never_reached_done_is_an_abort_even_without_a_reason():
    r = FlightReport(Path("run"), None, NOMINAL[:3])
    assert not r.completed and "did not reach done" in r.verdict()


def test_a_flight_that_never_took_off_says_so_without_a_flight_table():
    refused = [Transition(1.0, "connect", "arm", ""),
               Transition(12.0, "arm", "done", "not taking off: ...")]  # fmt: skip
    r = FlightReport(Path("run"), None, refused, "not taking off: the controllers ...")
    assert not r.completed and r.grounded
    assert r.verdict() == "flight ENDED ON THE GROUND: not taking off: the controllers ..."
    assert "RMSE" not in r.text() and "flight logs: run" in r.text()
    assert not report().grounded and "RMSE" in report().text()
