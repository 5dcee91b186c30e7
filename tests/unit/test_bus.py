"""The bus: topics, forwarding, per-topic conflation, malformed frames counted and dropped."""

import math
import time

import numpy as np
import pytest

from groundstation import codec
from groundstation import messages as m
from groundstation.bus import topics
from groundstation.bus.zmq_bus import Bus, BusAddress, Forwarder, address
from groundstation.config import BusSettings


def state(vehicle="cf1", t_s=1.0, seq=0, z=1.0):
    return m.VehicleState(
        t_s=t_s,
        seq=seq,
        vehicle=vehicle,
        source="mocap",
        position_m=(0.0, 0.0, z),
        velocity_m_s=(0.0, 0.0, 0.0),
        quaternion_xyzw=(0.0, 0.0, 0.0, 1.0),
        body_rates_rad_s=(0.0, 0.0, 0.0),
        valid=True,
    )


@pytest.fixture
def bus(tmp_path):
    where = BusAddress(f"ipc://{tmp_path}/pub", f"ipc://{tmp_path}/sub")
    fwd = Forwarder(where)
    fwd.start()
    b = Bus(where)
    yield b
    b.close()
    fwd.stop()


def until(predicate, timeout_s=3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.005)
    return predicate()


def wait_joined(pub, sub, probe):
    """Publish ``probe`` until ``sub`` sees it (subscriptions propagate asynchronously)."""

    def seen():
        pub.publish(probe)
        return sub.recv(timeout_ms=10)

    assert until(seen), "subscriber never joined"
    while sub.recv(timeout_ms=50) is not None:
        pass


def test_exact_topic_does_not_match_a_longer_name():
    assert not topics.topic("state", "cf10").startswith(topics.exact("state", "cf1"))
    assert topics.topic("state", "cf1").startswith(topics.stream_prefix("state"))
    assert topics.topic_of(state("cf2")) == b"state/cf2"
    with pytest.raises(topics.TopicError):
        topics.topic("state", "a b")
    with pytest.raises(topics.TopicError):
        topics.topic("nope")


def test_addresses_from_config(tmp_path):
    ipc = address(BusSettings(), tmp_path)
    assert ipc.publish == f"ipc://{tmp_path}/pub" and ipc.subscribe == f"ipc://{tmp_path}/sub"
    tcp = address(BusSettings(transport="tcp", base_port=47100))
    assert (tcp.publish, tcp.subscribe) == ("tcp://127.0.0.1:47100", "tcp://127.0.0.1:47101")
    with pytest.raises(ValueError):
        address(BusSettings())


def test_messages_cross_the_forwarder_in_order(bus):
    pub = bus.publisher()
    sub = bus.subscriber(topics.stream_prefix("state"))
    wait_joined(pub, sub, state(t_s=0.0))
    for i in range(50):
        pub.publish(state(seq=i, t_s=1.0 + i))
    got = []
    deadline = time.monotonic() + 2.0
    while len(got) < 50 and time.monotonic() < deadline:
        got += sub.drain()
        time.sleep(0.002)
    assert [g.seq for g in got] == list(range(50))
    assert sub.counts.dropped == 0


def test_conflation_keeps_the_latest_per_topic(bus):
    pub = bus.publisher()
    subs = {v: bus.subscriber(topics.exact("state", v), latest=True) for v in ("cf1", "cf2")}
    for v, sub in subs.items():
        wait_joined(pub, sub, state(v, t_s=0.0))
    for i in range(200):
        pub.publish(state("cf1", seq=i, t_s=1.0 + i))
        pub.publish(state("cf2", seq=1000 + i, t_s=1.0 + i))
    time.sleep(0.1)
    first = subs["cf1"].recv(timeout_ms=100)
    second = subs["cf2"].recv(timeout_ms=100)
    assert (first.vehicle, first.seq) == ("cf1", 199)
    assert (second.vehicle, second.seq) == ("cf2", 1199)
    assert subs["cf1"].recv() is None


def test_malformed_and_misplaced_frames_are_counted_and_dropped(bus):
    pub = bus.publisher()
    sub = bus.subscriber(topics.stream_prefix("state"))
    wait_joined(pub, sub, state(t_s=0.0))
    good = codec.encode(state("cf2", seq=5))
    pub.send_raw(b"state/cf1 \xc1\xff garbage")  # not msgpack
    pub.send_raw(b"state/cf1-without-separator")  # no payload at all
    pub.send_raw(topics.frame(b"state/cf1", good))  # cf2's state on cf1's topic
    pub.send_raw(topics.frame(b"state/cf2", codec.encode(m.Heartbeat(
        t_s=0.0, seq=0, process="x", state="ready"))))  # fmt: skip
    pub.publish(state("cf1", seq=7))
    msg = sub.recv(timeout_ms=1000)
    assert msg is not None and msg.seq == 7
    assert sub.counts.malformed == 2
    assert sub.counts.misplaced == 2
    assert bus.dropped() == 4


def test_expect_drops_other_types(bus):
    pub = bus.publisher()
    sub = bus.subscriber(topics.stream_prefix("verdict"), expect=m.Verdict)
    probe = m.Verdict(t_s=0.0, seq=0, level="ok", reasons=(), valid_for_s=0.1)
    wait_joined(pub, sub, probe)
    pub.send_raw(topics.frame(b"verdict", codec.encode(state())))
    pub.publish(m.Verdict(t_s=1.0, seq=1, level="stop", reasons=("x",), valid_for_s=0.1))
    msg = sub.recv(timeout_ms=1000)
    assert msg.level == "stop" and sub.counts.malformed == 1


def test_nan_fields_survive_the_bus(bus):
    pub = bus.publisher()
    sub = bus.subscriber(topics.stream_prefix("timing"))
    t = m.TimingStats(
        t_s=1.0,
        seq=0,
        process="radio_a",
        vehicle="cf1",
        period_ms=2.5,
        solve_ms=0.5,
        late_ticks=0,
        mocap_to_command_ms=math.nan,
        status="ok",
    )
    wait_joined(pub, sub, t)
    pub.publish(t)
    got = sub.recv(timeout_ms=500)
    assert math.isnan(got.mocap_to_command_ms)


def test_replayed_and_out_of_order_frames_are_dropped_within_an_incarnation(bus):
    pub = bus.publisher()
    sub = bus.subscriber(topics.stream_prefix("state"))
    wait_joined(pub, sub, state(t_s=0.0))
    old, new = b"1" * 16, b"2" * 16

    def send(incarnation, counter, seq):
        pub.send_raw(topics.frame(b"state/cf1", codec.encode(state(seq=seq)), incarnation, counter))

    for incarnation, counter, seq in [
        (old, 5, 1), (old, 6, 2), (old, 6, 3), (old, 4, 4),  # a replay, then one going back
        (new, 0, 5), (new, 1, 6),  # a restarted publisher: a new incarnation counts from 0
        (old, 6, 7), (old, 7, 8),  # the old incarnation replayed, then its next frame
    ]:  # fmt: skip
        send(incarnation, counter, seq)
    got, deadline = [], time.monotonic() + 10.0
    start = sub.counts.received
    while sub.counts.received - start < 8 and time.monotonic() < deadline:  # each one judged
        got += sub.drain()
        time.sleep(0.005)
    assert [g.seq for g in got] == [1, 2, 5, 6, 8]
    assert sub.counts.replayed == 3 and sub.counts.dropped == 3
    assert "after" in sub.counts.last_reason


def test_a_latest_value_subscriber_keeps_the_newest_valid_frame(bus):
    pub = bus.publisher()
    sub = bus.subscriber(topics.exact("state", "cf1"), latest=True, expect=m.VehicleState)
    wait_joined(pub, sub, state(t_s=0.0))
    pub.publish(state(seq=1, z=1.5))
    replay = topics.frame(b"state/cf1", codec.encode(state(seq=2, z=9.0)), pub.incarnation, 0)
    rng = np.random.default_rng(1)
    fuzz = [b"state/cf1 " + rng.bytes(int(rng.integers(0, 80))) for _ in range(10_000)]
    for data in [*fuzz, replay, b"state/cf1 garbage"]:
        pub.send_raw(data)
    time.sleep(0.3)
    got = sub.recv(timeout_ms=500)
    assert got is not None and got.position_m[2] == 1.5
    assert sub.counts.malformed == len(fuzz) + 1 and sub.counts.replayed == 1
    restarted = bus.publisher()  # a new incarnation: its count starts again at 0
    got = until(lambda: restarted.publish(state(seq=0, z=0.5)) or sub.recv(timeout_ms=10))
    assert got.position_m[2] == 0.5 and sub.counts.replayed == 1  # not a replay
    pub.publish(state(seq=3, z=2.5))
    assert until(lambda: sub.recv(timeout_ms=10)).position_m[2] == 2.5


def frame(t_s, seq, z=1.0):
    return m.MocapFrame(
        t_s=t_s, seq=seq, bodies=("cf1",), positions_m=(0.0, 0.0, z),
        quaternions_xyzw=(0.0, 0.0, 0.0, 1.0),
    )  # fmt: skip


def test_the_mock_mocap_source_hands_over_the_newest_frame_and_counts_the_skipped(bus):
    """As the libmotioncapture source does: a backlog of frames becomes one current frame (a
    starved mocap process must not publish its queue as a burst of states)."""
    from drivers.mocap.mock_source import MockMocapSource

    pub = bus.publisher()
    sub = bus.subscriber(topics.exact("frame"), latest=True, expect=m.MocapFrame)
    wait_joined(pub, sub, frame(0.0, 0))
    source = MockMocapSource(sub)
    for i in range(1, 4):
        pub.publish(frame(1.0 + i / 120.0, i, z=float(i)))
    time.sleep(0.1)
    assert source.wait_for_next_frame(0.1)
    assert source.frame_time_s == pytest.approx(1.0 + 3 / 120.0)
    assert source.rigid_bodies["cf1"].position[2] == 3.0
    assert (source.frames_total, source.skipped) == (3, 2)
    assert not source.wait_for_next_frame(0.02)
    pub.publish(frame(1.1, 4))
    assert source.wait_for_next_frame(0.5)
    assert (source.frames_total, source.skipped) == (4, 2)
