"""CurveZMQ on the bus (loopback tcp, curve forced on): only the keyed client gets through."""

import socket
import time

import pytest
import zmq
import zmq.auth

from groundstation import messages as m
from groundstation.bus import topics
from groundstation.bus.curve import CurveCredentials, CurveError, load_credentials
from groundstation.bus.zmq_bus import Bus, BusAddress, Forwarder
from groundstation.config import CurveKeys


def free_port_pair():
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port < 65000:
            with socket.socket() as a, socket.socket() as b:
                try:
                    a.bind(("127.0.0.1", port))
                    b.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
            return port
    raise RuntimeError("no free port pair")


@pytest.fixture
def keys(tmp_path):
    for name in ("server", "client", "rogue"):
        zmq.auth.create_certificates(tmp_path, name)
    return CurveKeys(
        server_public_key_file=tmp_path / "server.key",
        server_secret_key_file=tmp_path / "server.key_secret",
        client_public_key_file=tmp_path / "client.key",
        client_secret_key_file=tmp_path / "client.key_secret",
    ), tmp_path


@pytest.fixture
def secured(keys):
    curve_keys, _ = keys
    port = free_port_pair()
    where = BusAddress(f"tcp://127.0.0.1:{port}", f"tcp://127.0.0.1:{port + 1}")
    fwd = Forwarder(where, load_credentials(curve_keys, server=True))
    fwd.start()
    buses = []

    def bus(creds):
        b = Bus(where, creds)
        buses.append(b)
        return b

    yield bus, load_credentials(curve_keys)
    for b in buses:
        b.close()
    fwd.stop()


def verdict(level="ok", seq=0):
    return m.Verdict(t_s=1.0, seq=seq, level=level, reasons=(), valid_for_s=0.1)


def received_within(sub, pub, msg, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        pub.publish(msg)
        got = sub.recv(timeout_ms=20)
        if got is not None:
            return got
    return None


def test_keyed_client_talks_through_the_curve_bus(secured):
    bus, creds = secured
    client = bus(creds)
    sub = client.subscriber(topics.exact("verdict"), latest=True, expect=m.Verdict)
    got = received_within(sub, client.publisher(), verdict("warn"), 3.0)
    assert got is not None and got.level == "warn"


def forged():
    state = m.VehicleState(
        t_s=1.0, seq=99, vehicle="cf1", source="mocap", position_m=(5.0, 5.0, 5.0),
        velocity_m_s=(0.0, 0.0, 0.0), quaternion_xyzw=(0.0, 0.0, 0.0, 1.0),
        body_rates_rad_s=(0.0, 0.0, 0.0), valid=True,
    )  # fmt: skip
    command = m.Command(t_s=1.0, seq=99, vehicle="cf1", thrust_n=0.6,
                        body_rates_rad_s=(3.0, 0.0, 0.0), status="ok", state_t_s=1.0)  # fmt: skip
    return [state, command, verdict("stop", seq=99)]


def test_a_peer_without_the_key_cannot_publish(secured, keys):
    bus, creds = secured
    _, directory = keys
    sub = bus(creds).subscriber(*(topics.stream_prefix(s) for s in ("state", "command", "verdict")))
    honest = bus(creds).publisher()
    assert received_within(sub, honest, verdict("ok"), 3.0) is not None

    rogue_public, rogue_secret = zmq.auth.load_certificate(directory / "rogue.key_secret")
    wrong_key = CurveCredentials(creds.server_public, rogue_public, rogue_secret)
    attackers = [
        bus(None).publisher(),  # no CURVE at all
        bus(wrong_key).publisher(),  # CURVE with a key the bus does not know
    ]
    got = []
    deadline = time.monotonic() + 1.5
    while time.monotonic() < deadline:
        for a in attackers:
            for msg in forged():
                a.publish(msg)
        honest.publish(verdict("ok", seq=1))
        time.sleep(0.02)
        got += sub.drain()
    assert any(g.seq == 1 for g in got), "the honest publisher must still get through"
    assert not [g for g in got if g.seq == 99], "a keyless peer published on the bus"


def test_a_peer_without_the_key_cannot_listen(secured, keys):
    bus, creds = secured
    _, directory = keys
    rogue_public, rogue_secret = zmq.auth.load_certificate(directory / "rogue.key_secret")
    eavesdropper = bus(CurveCredentials(creds.server_public, rogue_public, rogue_secret))
    sub = eavesdropper.subscriber(topics.exact("verdict"), latest=True)
    assert received_within(sub, bus(creds).publisher(), verdict(), 1.0) is None


def test_missing_or_public_only_key_files_are_errors(keys):
    curve_keys, directory = keys
    with pytest.raises(CurveError, match="secret"):
        load_credentials(
            CurveKeys(
                server_public_key_file=curve_keys.server_public_key_file,
                server_secret_key_file=curve_keys.server_public_key_file,
                client_public_key_file=curve_keys.client_public_key_file,
                client_secret_key_file=curve_keys.client_secret_key_file,
            ),
            server=True,
        )
    with pytest.raises(CurveError):
        load_credentials(
            CurveKeys(
                server_public_key_file=directory / "absent.key",
                server_secret_key_file=curve_keys.server_secret_key_file,
                client_public_key_file=curve_keys.client_public_key_file,
                client_secret_key_file=curve_keys.client_secret_key_file,
            )
        )
