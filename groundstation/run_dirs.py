"""Where a run's files and sockets go: its run directory and its private socket directory.

Both are checked before either exists (a setup error leaves nothing behind): the socket
directory's paths must fit a unix socket's 107 bytes (groundstation.config.checks_paths).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from groundstation.config.checks_paths import socket_names, socket_path_problem
from groundstation.errors import SetupError

SOCKET_DIR_PREFIX = "gs-"


def fresh_socket_dir() -> Path:
    """A new private socket directory (mode 0700) in the temporary directory."""
    return Path(tempfile.mkdtemp(prefix=SOCKET_DIR_PREFIX))


def check_socket_room(config) -> None:
    """A per-run socket directory in the temporary directory must fit the socket paths."""
    if config.bus.ipc_dir is not None:
        return  # checked with the config
    probe = Path(tempfile.gettempdir()) / (SOCKET_DIR_PREFIX + "x" * 8)  # mkdtemp's 8 letters
    problem = socket_path_problem(probe, socket_names(config))
    if problem:
        raise SetupError(f"the temporary directory (TMPDIR): {problem}, or set bus.ipc_dir")


def fresh_run_dir(root: Path, formation: str) -> Path:
    """A new run directory under ``root``, named by the time and the formation."""
    stem = time.strftime("%Y%m%d-%H%M%S-") + "".join(c if c.isalnum() else "-" for c in formation)
    for i in range(1000):
        path = root / (stem if i == 0 else f"{stem}-{i}")
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
        except OSError as exc:
            raise SetupError(f"cannot make a run directory under {root}: {exc.strerror}") from None
    raise SetupError(f"no free run directory under {root}")
