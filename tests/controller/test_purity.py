"""The controller's pure modules stay pure: no transport, no viewer, no clock, no environment."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

CONTROLLER = Path(__file__).resolve().parents[2] / "services" / "controller"
SHELL = {"service.py"}  # the one module that wires the pure core to the bus
FORBIDDEN = {
    "zenoh",
    "rerun",
    "time",
    "os",
    "datetime",
    "socket",
    "threading",
    "subprocess",
    "asyncio",
    "random",
    "sys",
}
BENCH_ALLOWED = {("time", "perf_counter"), ("time", "perf_counter_ns")}

PURE = sorted(p for p in CONTROLLER.rglob("*.py") if p.name not in SHELL)


def imports(tree: ast.AST) -> list[tuple[str, str | None]]:
    out: list[tuple[str, str | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name.split(".")[0], None) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out += [(node.module.split(".")[0], a.name) for a in node.names]
    return out


def test_there_are_pure_modules():
    names = {str(p.relative_to(CONTROLLER)) for p in PURE}
    assert {
        "core.py",
        "interaction.py",
        "windows.py",
        "events.py",
        "balancing.py",
        "stabiliser.py",
        "mixer.py",
        "modes.py",
        "params.py",
        "laws/__init__.py",
        "laws/manual.py",
        "laws/assist.py",
        "laws/assist_rate.py",
        "laws/assist_turn.py",
        "laws/continuous.py",
    } <= names


@pytest.mark.parametrize("path", PURE, ids=lambda p: p.name)
def test_pure_module_imports(path):
    tree = ast.parse(path.read_text())
    for root, name in imports(tree):
        if path.name == "bench.py" and (root, name) in BENCH_ALLOWED:
            continue
        assert root not in FORBIDDEN, f"{path.name} imports {root}"
    source = path.read_text()
    assert not re.search(r"\benviron\b|\bgetenv\b", source), f"{path.name} reads the environment"
    if path.name != "__init__.py" or path.parent.name == "laws":
        doc = ast.get_docstring(tree)
        assert doc and doc.strip(), f"{path.name} has no module docstring"
