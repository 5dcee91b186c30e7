"""Checks of the hardware a setup names, made before the launcher creates anything (no run
or socket directory, no process): each failure is a SetupError naming the radio, vehicle or
host and why, which the CLI prints as one line with exit status 2.

In order (:func:`check_setup`): every real Crazyradio is plugged in; every vehicle answers
at its URI and its firmware is the one its thrust calibration was made with (the release
and, when recorded, the device type it reports: drivers.radio.probe, on the bare dongle,
which is then closed again for the link process); the motion-capture host answers with a
frame showing every configured body within ``mocap.connect_timeout_s`` (its libmotioncapture
connection is made in a child process that is killed when it does not answer in time,
drivers.mocap.motioncapture_source). On the dry-run's fake dongle the vehicles are the
emulated ones of the simulated world (``[plant.radio] switched_off`` leaves one silent,
``[plant.firmware] release`` is what they report); the mock mocap source has no host.
"""

from __future__ import annotations

import time

from drivers.mocap.base import MocapError
from drivers.radio.cflib_link import dongle_index
from drivers.radio.dongle import probe_crazyradio
from drivers.radio.probe import probe_vehicle
from groundstation.errors import SetupError

NETWORK_MOCAP = ("vicon", "optitrack", "qualisys", "vrpn")
CALIBRATE = "python -m tools.calibrate_thrust <config> --vehicle {vehicle}"


def check_setup(config) -> None:
    """Every check of the module docstring, in order; the first failure raises SetupError.
    (Tests replace the hardware by replacing this module's ``probe_crazyradio``,
    ``open_radio`` or ``open_motion_capture``.)"""
    check_radios(config, probe_crazyradio)
    check_vehicles(config, open_radio)
    check_mocap(config, open_motion_capture)


def check_radios(config, probe=probe_crazyradio) -> None:
    """Every radio on a real dongle (``dongle = "crazyradio"``) has its Crazyradio plugged in."""
    for name, radio in config.radios.items():
        if radio.dongle != "crazyradio":
            continue
        index = dongle_index(radio.uri_prefix + "/")
        why = probe(index)
        if why:
            raise SetupError(f"radios.{name}: no Crazyradio at USB index {index} ({why})")


def open_radio(config, radio: str):
    """The bare dongle of ``radio``, opened (it has ``close()``): the Crazyradio through
    cflib's driver, or a fake one with the simulated world's vehicles behind it."""
    rc = config.radios[radio]
    index = dongle_index(rc.uri_prefix + "/")
    if rc.dongle != "fake":
        from cflib.drivers.crazyradio import Crazyradio

        return Crazyradio(devid=index)
    from drivers.radio.fake_dongle import build_fake_dongle

    uris = {v: config.vehicles[v].radio_uri for v in config.vehicles_on(radio)}
    fake = build_fake_dongle(index, uris, config.plant.firmware,
                             loss_probability=config.plant.radio.loss_probability,
                             seed=config.plant.seed,
                             switched_off=config.plant.radio.switched_off)  # fmt: skip
    return fake.air.make_dongle()


def check_vehicles(config, open_dongle=open_radio) -> None:
    """Every vehicle answers at its URI, with the firmware its thrust calibration is for."""
    for radio in config.radios:
        dongle = open_dongle(config, radio)
        try:
            for vehicle in config.vehicles_on(radio):
                _check_vehicle(config, radio, vehicle, dongle)
        finally:
            dongle.close()


def _check_vehicle(config, radio: str, vehicle: str, dongle) -> None:
    uri = config.vehicles[vehicle].radio_uri
    answer = probe_vehicle(dongle, uri)
    if not answer.acked:
        raise SetupError(
            f"vehicles.{vehicle}: nothing answers at {uri} on radios.{radio} (switched off, "
            "out of range, or the wrong channel or address)"
        )
    why = config.vehicles[vehicle].thrust.firmware_mismatch(answer.release, answer.device_type)
    if why:
        raise SetupError(
            f"vehicles.{vehicle}: {uri} {why} (vehicles.{vehicle}.thrust): refusing to arm; "
            f"calibrate it for this firmware ({CALIBRATE.format(vehicle=vehicle)})"
        )


def open_motion_capture(config):
    """The configured network mocap source, connected (MocapError when it does not answer
    within ``mocap.connect_timeout_s``)."""
    from drivers.mocap.motioncapture_source import MotionCaptureSource

    return MotionCaptureSource.from_config(config.mocap, time.monotonic)


def check_mocap(config, open_mocap=open_motion_capture) -> None:
    """A network mocap host answers, and shows every configured body, within
    ``mocap.connect_timeout_s`` (each of the two waits)."""
    mocap = config.mocap
    if mocap.source not in NETWORK_MOCAP:
        return
    where = f"mocap: {mocap.source} at {mocap.hostname!r}"
    try:
        source = open_mocap(config)
    except MocapError as exc:
        raise SetupError(f"mocap: {exc}") from None
    try:
        wanted = {config.vehicles[v].mocap_body: v for v in config.vehicle_names}
        seen: set[str] = set()
        deadline = time.monotonic() + mocap.connect_timeout_s
        frames = 0
        while set(wanted) - seen and (left := deadline - time.monotonic()) > 0:
            if source.wait_for_next_frame(min(left, 0.1)):
                frames += 1
                seen |= set(source.rigid_bodies) & set(wanted)
        missing = [f"{b} ({wanted[b]})" for b in wanted if b not in seen]
    except MocapError as exc:
        raise SetupError(f"mocap: {exc}") from None
    finally:
        source.close()
    if missing:
        what = f"{frames} frames without" if frames else "no frame, so no"
        raise SetupError(f"{where}: {what} body {', '.join(missing)} within "
                         f"{mocap.connect_timeout_s:g} s (mocap.connect_timeout_s)")  # fmt: skip
