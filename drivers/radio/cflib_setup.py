"""Configuring a connected Crazyflie through cflib before flight: parameters written and read
back, the firmware's identity, a log block. Every call is bounded by a deadline
(time.monotonic) and raises LinkError naming the vehicle.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from cflib.crazyflie.log import LogConfig
from cflib.crtp.crtpstack import CRTPPacket, CRTPPort

from drivers.radio.base import LinkError

RATE_MODE_PARAMS: tuple[tuple[str, int], ...] = (
    ("stabilizer.controller", 1),
    ("stabilizer.estimator", 2),
    ("flightmode.stabModeRoll", 0),
    ("flightmode.stabModePitch", 0),
)
"""What a vehicle needs before it flies body rates: the PID controller (1) with roll and pitch
in rate mode (0) (stabilizer.c, crtp_commander_rpyt.c: both boot in angle mode, 1), and the
Kalman estimator (2), the one that fuses the external poses the link sends (the default,
estimator_complementary.c, drops position measurements): the onboard estimate a landing
handed to the high-level commander is flown from."""

VERSION_CHANNEL = 1
GET_FIRMWARE_VERSION, GET_DEVICE_TYPE_NAME = 1, 2  # platformservice.c versionCommand


@dataclass(frozen=True)
class FirmwareInfo:
    """What a vehicle's firmware says it is (platformservice.c)."""

    protocol_version: int
    release: str
    device_type: str


def _left(deadline: float) -> float:
    return max(deadline - time.monotonic(), 0.0)


def set_and_verify(cf, vehicle: str, name: str, value: float, deadline: float) -> None:
    """Write parameter ``name`` and read it back; LinkError if it does not read ``value``."""
    group, pname = name.split(".")
    got: queue.Queue = queue.Queue()

    def updated(full_name, text):
        got.put(text)

    cf.param.add_update_callback(group=group, name=pname, cb=updated)
    try:
        try:
            cf.param.set_value(name, value)
        except (KeyError, AttributeError) as exc:
            raise LinkError(f"{vehicle}: cannot write {name}: {exc}") from None
        _wait_value(got, vehicle, name, "write", deadline)
        cf.param.request_param_update(name)
        back = _wait_value(got, vehicle, name, "read-back", deadline)
    finally:
        cf.param.remove_update_callback(group=group, name=pname, cb=updated)
    if float(back) != float(value):
        raise LinkError(
            f"{vehicle}: {name} reads back {back} after writing {value}: refusing to fly "
            "(the firmware would read the setpoints differently)"
        )


def _wait_value(got: queue.Queue, vehicle: str, name: str, what: str, deadline: float) -> str:
    try:
        return got.get(timeout=_left(deadline))
    except queue.Empty:
        raise LinkError(f"{vehicle}: no answer to the {what} of {name} in time") from None


def firmware_info(cf, vehicle: str, deadline: float) -> FirmwareInfo:
    """Ask the firmware for its release and device type (the protocol version cflib read at
    connection); empty strings for what it does not answer in time."""
    answers: dict[int, str] = {}
    done = threading.Event()

    def reply(pk):
        if pk.channel == VERSION_CHANNEL and pk.data and pk.data[0] in (1, 2):
            answers[pk.data[0]] = bytes(pk.data[1:]).split(b"\0")[0].decode(errors="replace")
            if len(answers) == 2:
                done.set()

    cf.add_port_callback(CRTPPort.PLATFORM, reply)
    try:
        for command in (GET_FIRMWARE_VERSION, GET_DEVICE_TYPE_NAME):
            pk = CRTPPacket()
            pk.set_header(CRTPPort.PLATFORM, VERSION_CHANNEL)
            pk.data = (command,)
            cf.send_packet(pk)
        done.wait(min(_left(deadline), 1.0))
    finally:
        cf.remove_port_callback(CRTPPort.PLATFORM, reply)
    return FirmwareInfo(
        cf.platform.get_protocol_version(),
        answers.get(GET_FIRMWARE_VERSION, ""),
        answers.get(GET_DEVICE_TYPE_NAME, ""),
    )


def has_log_variable(cf, name: str) -> bool:
    """Whether the vehicle's log table of contents has ``name`` ("group.variable")."""
    try:
        return cf.log.toc.get_element_by_complete_name(name) is not None
    except (KeyError, ValueError, AttributeError):
        return False


def start_log(
    cf,
    vehicle: str,
    name: str,
    variables: list[str],
    period_ms: int,
    on_sample: Callable[[int, dict], None],
) -> LogConfig:
    """A running log block of ``variables`` every ``period_ms``; ``on_sample(firmware ms,
    {name: value})`` is called from cflib's incoming-packet thread."""
    block = LogConfig(name=name, period_in_ms=period_ms)
    for var in variables:
        block.add_variable(var)
    try:
        cf.log.add_config(block)
    except (KeyError, AttributeError) as exc:
        raise LinkError(f"{vehicle}: log block {name}: {exc}") from None
    block.data_received_cb.add_callback(lambda t, data, conf: on_sample(t, data))
    block.start()
    return block
