"""The pure pilot modules stay pure: no bus, no viewer, no clock, no environment, no devices."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

PURE_MODULES = [
    "services.pilot.inputs",
    "services.pilot.mapping",
    "services.pilot.script",
    "lab.pilots.synthetic",
]
FORBIDDEN = {"zenoh", "rerun", "time", "os", "datetime", "pygame", "termios", "subprocess"}
PROJECT_ROOTS = ("services", "schemas")


def _imports(module: str) -> set[str]:
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin is not None
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _closure(module: str) -> dict[str, set[str]]:
    """Imports of `module` and of every project module it pulls in, transitively."""
    seen: dict[str, set[str]] = {}
    parts = module.split(".")
    todo = [".".join(parts[: i + 1]) for i in range(len(parts))]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen[name] = _imports(name)
        for imported in seen[name]:
            if imported.split(".")[0] in PROJECT_ROOTS and importlib.util.find_spec(imported):
                parts = imported.split(".")
                # `import a.b.c` runs the packages a and a.b too
                todo.extend(".".join(parts[: i + 1]) for i in range(len(parts)))
    return seen


def test_the_check_catches_an_impure_module() -> None:
    assert "os" in _closure("services.pilot.keyboard")["services.pilot.keyboard"]


@pytest.mark.parametrize("module", PURE_MODULES)
def test_pure_module_imports(module: str) -> None:
    for name, imports in _closure(module).items():
        bad = {i for i in imports if i.split(".")[0] in FORBIDDEN}
        assert not bad, f"{name} (reached from {module}) imports {sorted(bad)}"
