"""The mock radio link: setpoints go over the bus to the mock plant process.

It sends what cflib's ``commander.send_setpoint`` would, as a LinkSetpoint message stamped
with the flight time it left the radio process. The plant process applies the configured
command latency, jitter and loss (models.plant.link) before the simulated firmware sees it.
The mock knows nothing of acknowledgements: ``acked`` and ``lost`` stay 0, latency NaN.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from drivers.radio.base import LinkCounters, LinkError
from drivers.radio.setpoint import Setpoint
from groundstation.messages import LinkSetpoint


class MockRadioLink:
    """A RadioLink publishing setpoints with ``publisher`` (a groundstation.bus Publisher)."""

    def __init__(
        self, radio: str, vehicles: Sequence[str], publisher, clock: Callable[[], float]
    ) -> None:
        self.radio = radio
        self.vehicles = tuple(vehicles)
        self.publisher = publisher
        self.clock = clock
        self._sent = dict.fromkeys(self.vehicles, 0)
        self._open = False

    def connect(self, timeout_s: float) -> None:
        self._open = True

    def send_setpoint(self, vehicle: str, setpoint: Setpoint) -> None:
        if not self._open:
            raise LinkError(f"{self.radio}: link not connected")
        if vehicle not in self._sent:
            raise LinkError(f"{self.radio} does not carry {vehicle!r}")
        self.publisher.publish(
            LinkSetpoint(
                t_s=self.clock(),
                seq=self.publisher.seq(),
                radio=self.radio,
                vehicle=vehicle,
                roll_deg_s=setpoint.roll,
                pitch_deg_s=setpoint.pitch,
                yawrate_deg_s=setpoint.yawrate,
                thrust_counts=setpoint.thrust,
            )
        )
        self._sent[vehicle] += 1

    def stats(self, vehicle: str) -> LinkCounters:
        return LinkCounters(sent=self._sent[vehicle])

    def close(self) -> None:
        self._open = False
