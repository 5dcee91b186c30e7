"""Hardware checks for a real Crazyradio; skipped unless CRAZYFLIE_URI is set.

This build registers no cflib radio link yet (the real driver is separate work), so the one
check here asks the registry for it and documents what is missing; it will be replaced by
link tests (connect, thrust lock, setpoint signs with props off) when the driver lands.
"""

import os

import pytest

from drivers import registry

pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not os.environ.get("CRAZYFLIE_URI"), reason="CRAZYFLIE_URI not set"),
]


def test_a_cflib_link_is_registered():
    assert "cflib" in registry.RADIO_LINKS, "no cflib radio link in this build yet"
