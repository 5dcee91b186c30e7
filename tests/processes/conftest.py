"""Fixtures for multi-process tests: launchers whose children are killed by pid afterwards."""

from pathlib import Path

import pytest

from groundstation.launch import Launcher, LaunchOptions

CONFIGS = Path(__file__).parent / "configs"


@pytest.fixture
def fly(tmp_path):
    """``fly(config_name, **options) -> (report, launcher)``; every child is gone afterwards."""
    launchers = []

    def run(name: str, **options):
        launcher = Launcher(
            LaunchOptions(CONFIGS / name, run_root=tmp_path, connect_timeout_s=90.0, **options)
        )
        launchers.append(launcher)
        return launcher.run(), launcher

    yield run
    for launcher in launchers:
        launcher.shutdown()
        alive = [n for n, c in launcher.children.items() if c.popen.poll() is None]
        assert not alive, f"processes left running: {alive}"
