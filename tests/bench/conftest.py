"""One real `blimp bench all --quick` run for the whole suite, read by every test that checks it.

Each group's figures are checked by the tests of its module; running the command once (the rt
group without busy hogs and 1 s per condition, which is all a check of the report's shape
needs) keeps the measured groups' CPU off the rest of the suite.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.helpers.procs import run_blimp


@pytest.fixture(scope="session")
def quick_bench(tmp_path_factory: pytest.TempPathFactory,
                ) -> tuple[subprocess.CompletedProcess[str], Path]:
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    result = run_blimp("bench", "all", "--quick", "--hogs", "0", "--seconds", "1",
                       "--json", str(out), timeout_s=400)
    return result, out
