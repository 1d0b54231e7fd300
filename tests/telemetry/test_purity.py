"""Layering: the synthetic source and config are pure; dashboards never touch the bus."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PURE = [REPO / "lab" / "telemetry" / "synthetic.py", REPO / "services" / "telemetry" /
        "config.py", REPO / "dashboards" / "frames.py"]


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("path", PURE, ids=lambda p: p.name)
def test_pure_modules_import_no_transport_recorder_or_clock(path: Path):
    roots = {name.split(".")[0] for name in _imports(path)}
    assert not roots & {"zenoh", "rerun", "time", "os"}
    assert {n for n in _imports(path) if n.startswith("dashboards")} <= {"dashboards.frames"}


@pytest.mark.parametrize("path", sorted((REPO / "dashboards").glob("*.py")), ids=lambda p: p.name)
def test_dashboards_do_not_import_zenoh_or_the_bus(path: Path):
    names = _imports(path)
    assert not any(n.split(".")[0] == "zenoh" for n in names)
    assert "services.common.bus" not in names
    assert ast.get_docstring(ast.parse(path.read_text())) or path.name == "__init__.py"


def test_importing_the_pure_modules_loads_neither_zenoh_nor_rerun():
    code = ("import sys, lab.telemetry.synthetic, services.telemetry.config, "
            "dashboards.frames; print(sorted({'zenoh', 'rerun'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                         timeout=60, check=True).stdout.strip()
    assert out == "[]"
