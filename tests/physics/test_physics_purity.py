"""The physics package stays a functional core: no bus, no recorder, no clock, no environment."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PHYSICS_DIR = Path(__file__).resolve().parents[2] / "services" / "driver" / "physics"
FORBIDDEN = {"zenoh", "rerun", "time", "os"}
# bench.py measures wall time by design; it is the one module allowed the clock.
PURE_MODULES = sorted(p for p in PHYSICS_DIR.glob("*.py") if p.name != "bench.py")


def _imported_roots(path: Path) -> set[str]:
    roots: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def test_there_are_modules_to_check() -> None:
    names = {p.name for p in PURE_MODULES}
    assert {"model.py", "imu.py", "disturbances.py", "batch.py", "plots.py"} <= names


@pytest.mark.parametrize("path", PURE_MODULES, ids=lambda p: p.name)
def test_pure_module_imports(path: Path) -> None:
    assert not (_imported_roots(path) & FORBIDDEN)


@pytest.mark.parametrize("path", sorted(PHYSICS_DIR.glob("*.py")), ids=lambda p: p.name)
def test_every_module_opens_with_a_docstring(path: Path) -> None:
    doc = ast.get_docstring(ast.parse(path.read_text()))
    assert doc, f"{path.name} has no module docstring"
