"""groundstation/viz is the only project code that imports rerun (the architecture's rule)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[2]
PACKAGES = ("groundstation", "models", "drivers", "tools")


def _imports_rerun(path: Path) -> bool:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if any(name.split(".")[0] == "rerun" for name in names):
            return True
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "rerun":
            return True
    return False


def test_only_the_viz_package_imports_rerun():
    viz = ROOT / "groundstation" / "viz"
    offenders = [
        str(path.relative_to(ROOT))
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        if viz not in path.parents and _imports_rerun(path)
    ]
    assert offenders == []
    assert _imports_rerun(viz / "view.py")  # the check sees an import when there is one
