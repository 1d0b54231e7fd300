"""The layering of the repository holds, and the checker that says so fails on a violation.

The rules live in tests/architecture/layers.py, the one place they are written (the purity
rule, the product/lab split, the transport and viewer rooms, no cycles); docs/architecture.md
shows them as its rendering (tests/architecture/test_docs.py).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tests.architecture.layers import (
    KNOWN,
    RERUN_ALLOWED,
    ZENOH_ALLOWED,
    cycles,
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
        "services/pilot/inputs.py",
        "services/mavlink/link.py",
        "services/mavlink/sticks.py",
        "services/telemetry/config.py",
        "dashboards/frames.py",
        "lab/experiment/metrics.py",
        "lab/telemetry/synthetic.py",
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
    "lab/__init__.py": "",
    "lab/bench.py": '"""A bench."""\nimport time\nfrom services.controller.core import law\n',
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
    "the product imports the lab": (
        "services/controller/service.py", '"""S."""\nfrom lab.bench import x\n',
        "the product imports the lab (lab.bench)"),
    "the product imports the lab lazily": (
        "dashboards/entities.py", '"""E."""\ndef f():\n    import lab\n',
        "the product imports the lab (lab)"),
    "a module imports the tests": (
        "lab/bench.py", '"""B."""\nfrom tests.helpers.procs import BLIMP\n',
        "imports the tests (tests.helpers"),
    "a schema imports the lab": (
        "schemas/pilot.py", '"""P."""\nfrom lab.bench import x\n', "a schema imports lab.bench"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_the_checker_reports_a_violation(tmp_path, case):
    rel, text, says = BROKEN[case]
    found = violations(tree(tmp_path, {rel: text}))  # the clean tree has none
    assert any(v.startswith(rel + ":") and says in v for v in found), found


def test_an_import_cycle_is_reported_even_through_a_lazy_import(tmp_path):
    found = violations(tree(tmp_path, {
        "services/controller/mixer.py":
            '"""M."""\ndef f():\n    from services.controller import core\n',
    }))
    assert found == ["services/controller/core.py: import cycle: services.controller.core -> "
                     "services.controller.mixer -> services.controller.core"]


def test_a_longer_cycle_is_named_in_order_and_a_module_importing_its_package_is_none(tmp_path):
    modules = scan(tree(tmp_path, {
        "services/pilot/__init__.py": '"""Pilot."""\nfrom services.pilot import synthetic\n',
        "services/pilot/synthetic.py": '"""P."""\nfrom services.pilot import mapping\n',
        "services/pilot/mapping.py": '"""M."""\nfrom services.pilot.scene import R\n',
        "services/pilot/scene.py": '"""S."""\nimport services.pilot.synthetic\n',
    }))
    assert cycles(modules) == [["services.pilot.mapping", "services.pilot.scene",
                                "services.pilot.synthetic"]]


def test_this_tree_has_no_import_cycle():
    assert cycles(scan(REPO)) == []
