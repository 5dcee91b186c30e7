"""The dry-run's fake Crazyradio, assembled: one emulated vehicle per URI on a FakeAir, wired
to the plant process (drivers.radio.plant_wire) when a socket directory is given.

Only the dongle differs from a flight: the URIs are the vehicles' real ``radio://`` URIs,
and cflib's radio driver opens this dongle instead of the USB one (drivers.radio.dongle).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from cflib.crtp.radiodriver import RadioDriver

from drivers.radio.crtp_emulator import CrtpEmulator
from drivers.radio.fake_air import CRAZYRADIO_2, FakeAir, RadioTiming
from drivers.radio.plant_wire import EmulatorSockets
from models.plant.settings import FirmwareSettings


@dataclass
class FakeDongle:
    """A fake dongle: its air, its vehicles' emulators, and what to close afterwards."""

    air: FakeAir
    emulators: dict[str, CrtpEmulator]
    closers: list[Callable[[], None]] = field(default_factory=list)

    def close(self) -> None:
        for close in self.closers:
            close()
        self.closers.clear()


def build_fake_dongle(
    devid: int,
    uris: Mapping[str, str],
    firmware: FirmwareSettings,
    *,
    loss_probability: float = 0.0,
    seed: int = 0,
    ipc_dir: Path | str | None = None,
    clock: Callable[[], float] | None = None,
    timing: RadioTiming = CRAZYRADIO_2,
    switched_off: Iterable[str] = (),
) -> FakeDongle:
    """The fake dongle ``devid`` with an emulated Crazyflie at each URI.

    With ``ipc_dir`` the emulators send the plant the packets its firmware acts on and log
    the plant's telemetry; without, they answer the connection and log quiet defaults
    (tests, the radio benchmark). ``clock`` stamps packets for the plant (the flight clock).
    The vehicles in ``switched_off`` never answer (models.plant.settings RadioSettings).
    """
    air = FakeAir(devid, timing, loss_probability, seed=seed * 7919 + devid)
    sockets = EmulatorSockets(ipc_dir, list(uris)) if ipc_dir is not None else None
    emulators = {}
    for name, uri in uris.items():
        _, channel, datarate, address, _ = RadioDriver.parse_uri(uri)
        kwargs = {}
        if sockets is not None:
            kwargs = {"to_plant": sockets.sender(name), "telemetry": sockets.telemetry(name)}
        if clock is not None:
            kwargs["clock"] = clock
        emulators[name] = CrtpEmulator(name, firmware, **kwargs)
        air.add(channel, datarate, address, emulators[name])
        if name in switched_off:
            air.silence(emulators[name])
    dongle = FakeDongle(air, emulators)
    if sockets is not None:
        dongle.closers.append(sockets.close)
    return dongle
