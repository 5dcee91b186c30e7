"""The one registry of hardware edges: config names -> radio links and mocap sources.

Radio links: ``link = "cflib"`` is drivers.radio.cflib_link.CflibRadioLink on the radio's
Crazyradio; with ``dongle = "fake"`` (the dry-run) the dongle is drivers.radio.fake_dongle's,
its emulated vehicles wired to the mock plant process through the run's socket directory.
``link = "mock"`` (the old bus-level mock link) is no longer built.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.mocap.base import MocapSource
from drivers.mocap.mock_source import MockMocapSource
from drivers.mocap.motioncapture_source import MotionCaptureSource
from drivers.mocap.replay_source import ReplayMocapSource
from drivers.radio.base import RadioLink


class RegistryError(LookupError):
    """The config asks for an edge this build does not have."""


@dataclass(frozen=True)
class EdgeContext:
    """What edge factories may use: the process's bus, a publisher, its flight clock, and the
    run's socket directory (``--ipc-dir``; None: taken from an ipc bus's address)."""

    bus: Any
    publisher: Any
    clock: Any
    ipc_dir: Path | None = None
    frames: Any = None  # the mock mocap source's frame subscriber (the mocap process's)


def socket_dir(ctx: EdgeContext) -> Path | None:
    """The run's socket directory: ``ctx.ipc_dir``, else the directory of an ipc bus."""
    if ctx.ipc_dir is not None:
        return Path(ctx.ipc_dir)
    where = getattr(getattr(ctx.bus, "where", None), "publish", "")
    if isinstance(where, str) and where.startswith("ipc://"):
        return Path(where[len("ipc://") :]).parent
    return None


def _cflib_link(config, radio: str, ctx: EdgeContext) -> RadioLink:
    from drivers.radio.cflib_link import CflibRadioLink, dongle_index

    rc = config.radios[radio]
    uris = {v: config.vehicles[v].radio_uri for v in config.vehicles_on(radio)}
    cache = rc.toc_cache_dir
    if cache is not None and not cache.is_absolute():
        cache = Path(config.source).parent / cache
    fake, closers = None, []
    if rc.dongle == "fake":
        fake, closers = _fake_dongle(config, radio, uris, ctx, dongle_index)
    return CflibRadioLink(
        radio,
        uris,
        cache_dir=cache,
        fake_air=fake,
        emergency_stop_watchdog=rc.emergency_stop_watchdog,
        extpose_rate_hz=rc.extpose_rate_hz,
        on_close=closers,
    )


def _fake_dongle(config, radio: str, uris, ctx: EdgeContext, dongle_index):
    from drivers.radio.fake_dongle import build_fake_dongle

    ipc_dir = socket_dir(ctx)
    if ipc_dir is None:
        raise RegistryError(
            f"radios.{radio}: dongle 'fake' reaches the mock plant through the run's socket "
            "directory; pass EdgeContext(ipc_dir=...) (the process's --ipc-dir)"
        )
    devid = dongle_index(next(iter(uris.values())))
    fake = build_fake_dongle(
        devid,
        uris,
        config.plant.firmware,
        loss_probability=config.plant.radio.loss_probability,
        seed=config.plant.seed,
        ipc_dir=ipc_dir,
        clock=ctx.clock.now,
        switched_off=config.plant.radio.switched_off,
    )
    return fake.air, [fake.close]


def _mock_link(config, radio: str, ctx: EdgeContext) -> RadioLink:
    raise RegistryError(
        f"radios.{radio}: link 'mock' (the bus-level mock link) was removed; use "
        "link = 'cflib' with dongle = 'fake' and the vehicles' radio:// URIs"
    )


def _network_mocap(config, ctx: EdgeContext) -> MocapSource:
    return MotionCaptureSource.from_config(config.mocap, ctx.clock.now)


def _replay_mocap(config, ctx: EdgeContext) -> MocapSource:
    bodies = {v: config.vehicles[v].mocap_body for v in config.vehicle_names}
    return ReplayMocapSource(
        config.mocap.replay_log, bodies, ctx.clock.now, ctx.clock.sleep_until, start_delay_s=1.0
    )


RADIO_LINKS: dict[str, Callable[[Any, str, EdgeContext], RadioLink]] = {
    "cflib": _cflib_link,
    "mock": _mock_link,
}
MOCAP_SOURCES: dict[str, Callable[[Any, EdgeContext], MocapSource]] = {
    "mock": lambda config, ctx: MockMocapSource(ctx.frames),
    "vicon": _network_mocap,
    "optitrack": _network_mocap,
    "qualisys": _network_mocap,
    "vrpn": _network_mocap,
    "replay": _replay_mocap,
}


def radio_link(config, radio: str, ctx: EdgeContext) -> RadioLink:
    """The link of ``radio`` as its ``link`` and ``dongle`` keys say (not yet connected)."""
    kind = config.radios[radio].link
    factory = RADIO_LINKS.get(kind)
    if factory is None:
        raise RegistryError(
            f"radios.{radio}: link {kind!r} has no driver in this build "
            f"(available: {', '.join(sorted(RADIO_LINKS))})"
        )
    return factory(config, radio, ctx)


def mocap_source(config, ctx: EdgeContext) -> MocapSource:
    """The motion-capture source the ``[mocap]`` table names."""
    factory = MOCAP_SOURCES.get(config.mocap.source)
    if factory is None:
        raise RegistryError(f"mocap.source {config.mocap.source!r} has no driver")
    return factory(config, ctx)
