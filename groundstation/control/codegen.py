"""Generated C code for casadi functions: a cached build step outside the flight path.

``compiled(fn)`` writes ``fn`` as C, and loads the shared library built from it under the cache
directory (``$GROUNDSTATION_CACHE`` or ``~/.cache/groundstation``), compiling it with the
system C compiler only when no library for that exact source and those flags exists yet. The
key is a hash of the generated source, so any change to the problem or to the code that builds
it gets a fresh build. Without a compiler the interpreted function is returned and the reason
is logged.
"""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

DEFAULT_FLAGS = ("-O3", "-march=native")


def cache_dir() -> Path:
    root = os.environ.get("GROUNDSTATION_CACHE") or Path.home() / ".cache" / "groundstation"
    path = Path(root) / "codegen"
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiled(fn: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> ca.Function:
    """``fn`` as a compiled external function, built once per generated source."""
    name = fn.name()
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(fn)
        gen.generate(tmp + os.sep)
        source = Path(tmp) / f"{name}.c"
        key = source.read_bytes() + repr((flags, _machine())).encode()
        digest = hashlib.sha256(key).hexdigest()[:20]
        library = cache_dir() / f"{name}_{digest}.so"
        if not library.exists() and not _compile(source, library, flags):
            return fn
    return ca.external(name, str(library))


def _machine() -> str:
    """What -march=native depends on: the CPU model (a cache may be shared between hosts)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return platform.machine() + line
    except OSError:
        pass
    return platform.machine() + platform.processor()


def _compile(source: Path, library: Path, flags: tuple[str, ...]) -> bool:
    compiler = shutil.which(os.environ.get("CC", "gcc"))
    if compiler is None:
        log.warning("no C compiler found: %s runs interpreted", source.stem)
        return False
    partial = source.with_suffix(".so")
    result = subprocess.run(
        [compiler, "-shared", "-fPIC", *flags, "-o", str(partial), str(source)],
        capture_output=True,
        text=True,
        check=False,
    )
    if result.returncode != 0:
        log.warning(
            "compiling %s failed, running interpreted: %s", source.stem, result.stderr[-500:]
        )
        return False
    shutil.move(str(partial), str(library.with_suffix(".tmp")))
    os.replace(library.with_suffix(".tmp"), library)  # never load half a file
    return True
