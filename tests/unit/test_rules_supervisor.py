"""The supervisor shell's pieces: its team from the config, message dispatch, and a malformed
frame on the bus that does not displace the good one before it."""

import math
import time

from groundstation import codec
from groundstation import messages as m
from groundstation.bus import topics
from groundstation.bus.zmq_bus import Bus, BusAddress, Forwarder
from groundstation.config import load_config
from groundstation.processes import supervisor
from groundstation.safety import rules

CFG = load_config("config/tight_istack.toml")


def state(vehicle="cf1", t_s=1.0):
    return m.VehicleState(
        t_s=t_s,
        seq=0,
        vehicle=vehicle,
        source="mocap",
        position_m=(0.0, 0.0, 1.0),
        velocity_m_s=(0.0, 0.0, 0.0),
        quaternion_xyzw=(0.0, 0.0, 0.0, 1.0),
        body_rates_rad_s=(0.0, 0.0, 0.0),
        valid=True,
    )


def test_the_team_comes_from_the_config():
    team, sources = supervisor.team_of(CFG)
    assert team.vehicles == ("cf1", "cf2", "cf3")
    assert team.command_rate_hz == {"cf1": 400.0, "cf2": 400.0, "cf3": 200.0}
    assert sources.controllers == {"ctl-radio_a", "ctl-radio_b", "ctl-radio_c"}
    assert "link-radio_a" in sources.links and "link-radio_a-standby" in sources.links
    assert team.processes["mocap"] is True and "supervisor" not in team.processes


def test_take_dispatches_by_type_and_ignores_strangers():
    team, sources = supervisor.team_of(CFG)
    mem = rules.Memory()
    mem = supervisor.take(mem, state("cf1", 1.0), 1.0, CFG, team, sources)
    mem = supervisor.take(mem, state("cf9", 1.0), 1.0, CFG, team, sources)
    assert set(mem.states) == {"cf1"}
    link_timing = m.TimingStats(
        t_s=1.0,
        seq=0,
        process="link-radio_a",
        vehicle="cf1",
        period_ms=2.5,
        solve_ms=0.1,
        late_ticks=9,
        mocap_to_command_ms=math.nan,
        status="ok",
    )
    mem = supervisor.take(mem, link_timing, 1.0, CFG, team, sources)
    assert "cf1" not in mem.controllers  # not a controller's timing
    assert mem.to_radio_ms == {}  # a command the link's guard flew: no tick behind it
    from_tick = m.TimingStats(**{**vars(link_timing), "mocap_to_command_ms": 9.0})
    mem = supervisor.take(mem, from_tick, 1.0, CFG, team, sources)
    assert mem.to_radio_ms == {"cf1": ((1.0, 0.1),)} and "cf1" not in mem.controllers
    ctl_timing = m.TimingStats(**{**vars(link_timing), "process": "ctl-radio_a"})
    mem = supervisor.take(mem, ctl_timing, 1.0, CFG, team, sources)
    assert mem.controllers["cf1"].late == ((1.0, 9),)
    stats = m.LinkStats(
        t_s=1.0,
        seq=0,
        radio="radio_a",
        vehicle="cf2",
        sent=5,
        acked=5,
        lost=0,
        latency_ms=1.0,
        battery_v=4.0,
        thrust_n=0.0,
    )
    mem = supervisor.take(mem, stats, 1.0, CFG, team, sources)
    assert mem.battery["cf2"].ocv_v > 4.0
    cut = m.FlightEvent(
        t_s=1.0,
        seq=0,
        source="link-radio_b",
        kind="vehicle_cut",
        vehicle="cf3",
        detail="controller silent",
    )
    other = m.FlightEvent(
        t_s=1.0,
        seq=0,
        source="link-radio_a",
        kind="link_failsafe",
        vehicle="cf1",
        detail="takeover",
    )
    mem = supervisor.take(mem, other, 1.0, CFG, team, sources)
    mem = supervisor.take(mem, cut, 1.0, CFG, team, sources)
    assert mem.cut == {"cf3": "link-radio_b: controller silent"}


def test_a_malformed_newest_frame_does_not_hide_the_good_state(tmp_path):
    where = BusAddress(f"ipc://{tmp_path}/pub", f"ipc://{tmp_path}/sub")
    fwd = Forwarder(where)
    fwd.start()
    bus = Bus(where)
    try:
        pub = bus.publisher()
        sub = bus.subscriber(*(topics.stream_prefix(s) for s in supervisor.STREAMS))
        deadline = time.monotonic() + 3.0
        while not sub.drain() and time.monotonic() < deadline:  # wait for the subscription
            pub.publish(state("cf1", 0.5))
            time.sleep(0.01)
        pub.publish(state("cf1", 1.0))
        pub.send_raw(topics.frame(b"state/cf1", b"\x93garbage"))
        pub.send_raw(topics.frame(b"state/cf1", codec.encode(state("cf2", 1.1))))  # misplaced
        time.sleep(0.2)
        team, sources = supervisor.team_of(CFG)
        mem = rules.Memory()
        for msg in sub.drain():
            mem = supervisor.take(mem, msg, 1.05, CFG, team, sources)
        assert mem.states["cf1"].t_s == 1.0 and "cf2" not in mem.states
        assert sub.counts.malformed == 1 and sub.counts.misplaced == 1
    finally:
        bus.close()
        fwd.stop()
