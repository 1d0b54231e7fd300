"""The layering of the repository holds, and the checker that says so fails on a violation.

The rules live in tests/architecture/layers.py (and docs/architecture.md says why). This test
subsumes tests/physics/test_physics_purity.py (removed) and is a superset of the import part of
tests/controller/test_purity.py (the controller's own, kept by its owner).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tests.architecture.layers import (
    KNOWN,
    RERUN_ALLOWED,
    ZENOH_ALLOWED,
    pure_modules,
    scan,
    violations,
)

REPO = Path(__file__).resolve().parents[2]


def test_the_layering_holds_on_this_tree():
    found = violations(REPO)
    unexpected = [v for v in found if v.split(":")[0] not in KNOWN]
    assert unexpected == []


def test_every_known_violation_still_exists_so_the_list_only_shrinks():
    offenders = {v.split(":")[0] for v in violations(REPO)}
    fixed = sorted(set(KNOWN) - offenders)
    assert fixed == [], f"fixed: remove from KNOWN in tests/architecture/layers.py: {fixed}"


def test_the_rules_cover_the_pure_cores_and_name_only_real_files():
    pure = {m.rel for m in pure_modules(scan(REPO))}
    assert {
        "schemas/codec.py",
        "services/common/vehicle.py",
        "services/controller/core.py",
        "services/controller/windows.py",
        "services/controller/events.py",
        "services/controller/mixer.py",
        "services/controller/modes.py",
        "services/controller/params.py",
        "services/controller/laws/assist.py",
        "services/driver/physics/model.py",
        "services/driver/physics/imu.py",
        "services/pilot/mapping.py",
        "lab/pilots/synthetic.py",
        "lab/pilots/neuromuscular.py",
        "services/pilot/script.py",
        "lab/experiment/metrics.py",
    } <= pure
    assert not pure & {"services/controller/service.py", "services/controller/bench.py"}
    for rel in ZENOH_ALLOWED:
        assert (REPO / rel).is_file(), rel
    for pattern in RERUN_ALLOWED:
        assert list(REPO.glob(pattern)), pattern


# --- the checker fails on violations: synthetic trees --------------------------------------------

CLEAN = {
    "schemas/__init__.py": "",
    "schemas/pilot.py": '"""Pilot messages."""\nfrom pydantic import BaseModel\n',
    "services/__init__.py": "",
    "services/common/__init__.py": "",
    "services/common/bus.py": '"""The bus."""\nimport threading\nimport zenoh\n',
    "services/common/vehicle.py": '"""Vehicle parameters."""\nimport tomllib\n',
    "services/controller/__init__.py": "",
    "services/controller/core.py":
        '"""The law."""\nfrom schemas.pilot import BaseModel\nfrom . import mixer\n',
    "services/controller/mixer.py": '"""The mixer."""\nimport numpy as np\n',
    "services/controller/service.py":
        '"""The shell."""\nimport time\nfrom services.common.bus import x\n',
    "services/pilot/__init__.py": "",
    "lab/pilots/synthetic.py": '"""A pilot."""\nimport random\nrng = random.Random(3)\n',
    "services/telemetry/__init__.py": "",
    "services/telemetry/service.py": '"""Telemetry."""\nimport rerun as rr\n',
    "dashboards/__init__.py": "",
    "dashboards/entities.py":
        '"""Entities."""\nimport rerun\nfrom services.common.vehicle import V\n',
}


def tree(root: Path, changes: dict[str, str]) -> Path:
    for rel, text in {**CLEAN, **changes}.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return root


def test_a_clean_synthetic_tree_passes(tmp_path):
    assert violations(tree(tmp_path, {})) == []


BROKEN = {
    "a pure module imports zenoh": (
        "services/controller/core.py", '"""The law."""\nimport zenoh\n', "zenoh"),
    "a pure module reads the wall clock": (
        "services/controller/mixer.py", '"""M."""\nfrom time import monotonic\n', "time"),
    "a lazy import in a function counts": (
        "services/controller/mixer.py", '"""M."""\ndef f():\n    import threading\n', "threading"),
    "a pure module reaches zenoh through the shell": (
        "services/controller/core.py", '"""L."""\nfrom .service import run\n',
        "services.controller.service -> time"),
    "a relative import of a non-pure helper is followed": (
        "services/controller/core.py", '"""L."""\nfrom ..common import bus\n',
        "services.common.bus"),
    "importlib with a constant name counts": (
        "services/controller/mixer.py",
        '"""M."""\nimport importlib\nimportlib.import_module("rerun")\n', "rerun"),
    "a pure module reads the environment": (
        "services/common/vehicle.py", '"""V."""\nfrom os import environ\n', "os"),
    "a pure module uses the global random state": (
        "lab/pilots/synthetic.py", '"""P."""\nimport random\nx = random.uniform(0, 1)\n',
        "random.uniform"),
    "a shell imports zenoh itself": (
        "services/telemetry/service.py", '"""T."""\nimport zenoh\n', "imports zenoh"),
    "a shell that is not telemetry imports rerun": (
        "services/controller/service.py", '"""S."""\nimport rerun\n', "imports rerun"),
    "a schema imports a service": (
        "schemas/pilot.py", '"""P."""\nfrom services.controller.mixer import M\n',
        "a schema imports services.controller.mixer"),
    "the dashboards import a shell": (
        "dashboards/entities.py", '"""E."""\nfrom services.controller.service import run\n',
        "the dashboards import services.controller.service"),
    "a module without a docstring": (
        "services/controller/mixer.py", "import numpy\n", "no module docstring"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_the_checker_reports_a_violation(tmp_path, case):
    rel, text, says = BROKEN[case]
    found = violations(tree(tmp_path, {rel: text}))  # the clean tree has none
    assert any(v.startswith(rel + ":") and says in v for v in found), found
