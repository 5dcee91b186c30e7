"""The socket-free parts of the processes: reference grid, mocap estimation and sources,
arguments, the graph (the per-tick core: tests/unit/test_loop.py; the radio path and the
plant's world: tests/unit/test_cflib_*.py, test_fake_dongle*.py)."""

import math
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from drivers.mocap.base import Quaternion, RigidBody, body_from_xyzw, pose_xyzw
from drivers.mocap.replay_source import ReplayMocapSource
from groundstation import compose
from groundstation.clock import MonotonicClock, SimulatedClock, make_clock
from groundstation.config import load_config
from groundstation.control.reference import ReferenceTable
from groundstation.processes.children import Children
from groundstation.processes.common import ProcessArgs, parse_args
from groundstation.processes.graph import process_graph, supervised
from groundstation.processes.mocap import StateEstimator
from models.flightlog import FlightLogWriter

CONFIGS = Path(__file__).parent / "configs"
CFG = load_config(CONFIGS / "short_istack.toml")


def test_grid_reference_matches_the_trajectory():
    ref = compose.references(CFG)["cf1"]
    grid = ReferenceTable.of(ref, dt=0.002)
    offsets = 0.05 * np.arange(21)
    for t0 in (0.0, 0.0013, 1.77, 4.2, ref.duration_s - 0.3, ref.duration_s + 2.0):
        assert np.max(np.abs(grid.sample(t0 + offsets) - ref.sample(t0 + offsets))) < 1e-4
    for times in (np.array([0.3, 0.31, 1.0]), np.array([2.5]), np.array([0.4, 0.4])):
        assert np.max(np.abs(grid.sample(times) - ref.sample(times))) < 1e-4


def test_mocap_edge_converts_scalar_first_rotations():
    half = math.radians(30.0) / 2
    body = RigidBody("cf1", np.array([1.0, 2.0, 3.0]), Quaternion(math.cos(half), 0.0, 0.0,
                                                                  math.sin(half)))  # fmt: skip
    p, q = pose_xyzw(body)
    assert p == (1.0, 2.0, 3.0) and q == pytest.approx((0.0, 0.0, math.sin(half), math.cos(half)))
    assert pose_xyzw(body_from_xyzw("x", p, q)) == (p, q)


def test_state_estimator_velocity_and_occlusion():
    est = StateEstimator({"cf1": "body1", "cf2": "body2"}, cutoff_hz=1000.0)
    frame = {n: body_from_xyzw(n, (0.0, 0.0, 1.0), (0, 0, 0, 1)) for n in ("body1", "body2")}
    est.frame(frame, 0.0)
    moved = {"body1": body_from_xyzw("body1", (0.01, 0.0, 1.0), (0, 0, 0, 1))}
    out = {row[0]: row for row in est.frame(moved, 0.01)}
    assert out["cf1"][2][0] == pytest.approx(1.0, rel=0.02) and out["cf1"][4] is True
    assert out["cf2"][4] is False and out["cf2"][1] == (0.0, 0.0, 1.0)


def test_replay_source_plays_a_log_in_order(tmp_path):
    writer = FlightLogWriter(tmp_path, "mocap")
    for k in range(5):
        t = 0.01 * k
        writer.append_state(t, "cf1", (0.1 * k, 0, 1), (0, 0, 0), (0, 0, 0, 1))
        writer.append_state(t, "cf2", (0, 0.1 * k, 1), (0, 0, 0), (0, 0, 0, 1))
    writer.close()
    clock = SimulatedClock(100.0)
    src = ReplayMocapSource(tmp_path, {"cf1": "b1", "cf2": "b2"}, clock.now, clock.sleep_until)
    seen = []
    while src.wait_for_next_frame(1.0):
        seen.append((clock.now(), src.rigid_bodies["b1"].position[0], set(src.rigid_bodies)))
    assert [round(s[1], 6) for s in seen] == [0.0, 0.1, 0.2, 0.3, 0.4]
    assert seen[-1][0] == pytest.approx(100.04) and seen[0][2] == {"b1", "b2"}
    assert src.finished


def test_process_arguments_round_trip(tmp_path):
    args = ProcessArgs(Path("c.toml"), tmp_path, "ctl-radio_a", "radio_a", 12.5, "wall",
                       tmp_path, 42, -10, 50)  # fmt: skip
    assert parse_args(args.argv(), "controller") == args


def test_graph_names_every_process_once():
    names = [s.name for s in process_graph(CFG)]
    assert names[0] == "bus" and len(names) == len(set(names))
    assert {"plant", "mocap", "supervisor", "ctl-radio_a", "link-radio_a", "ctl-radio_b",
            "link-radio_b", "link-radio_a-standby", "bus-standby", "mocap-standby",
            "viewer"} <= set(names)  # fmt: skip
    assert not any(n.startswith("ctl-cf") for n in names), "one controller process per radio"
    off = replace(CFG, viewer=replace(CFG.viewer, mode="off"))
    assert "viewer" not in [s.name for s in process_graph(off)]
    watched = supervised(CFG)
    assert "bus" not in watched and "supervisor" not in watched and watched["launcher"]
    assert watched["viewer"] is False and watched["ctl-radio_a"] is True
    assert watched["link-radio_a-standby"] is False and watched["bus-standby"] is False
    assert watched["mocap-standby"] is False
    no_standbys = [s.name for s in process_graph(CFG, standby=False)]
    assert not [n for n in no_standbys if "standby" in n]


def test_a_restarted_process_comes_back_as_the_standby_only_when_it_has_one(tmp_path):
    """The old standby has taken over by the time the dead process restarts: the restarted
    one is the new standby; without a standby in the graph it resumes the flight itself
    (it would otherwise wait for a lock nobody holds)."""

    def children(standby):
        specs = {s.name: s for s in process_graph(CFG, standby=standby)}
        def args_of(spec):
            return ProcessArgs(tmp_path / "c.toml", tmp_path, spec.name)

        kids = Children(tmp_path, args_of, lambda kind, detail: None)
        kids.by_name = {n: SimpleNamespace(spec=s) for n, s in specs.items()}
        return kids, specs

    kids, specs = children(standby=True)
    for name in ("bus", "mocap", "link-radio_a"):
        args = kids._args(specs[name], resume=True)
        assert args.standby and not args.resume, name
    assert kids._args(specs["plant"], resume=True).resume
    assert not kids._args(specs["bus"], resume=False).standby, "the first start is the active"
    kids, specs = children(standby=False)
    args = kids._args(specs["link-radio_a"], resume=True)
    assert args.resume and not args.standby


def test_clocks():
    c = SimulatedClock(1.0)
    c.sleep_until(2.5)
    assert c.now() == 2.5
    with pytest.raises(ValueError):
        c.advance(-1.0)
    m = MonotonicClock(time.monotonic() - 10.0)
    assert 10.0 <= m.now() < 11.0
    assert abs(make_clock("wall", time.time()).now()) < 1.0
