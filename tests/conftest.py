"""Suite-wide isolation from whatever else runs on the machine.

`blimp sim` writes a session file per vehicle id and refuses a second session of the same id
(services/session.py). Without this, a user's own `blimp sim` (or a second test run) holding
vehicle id `blimp1` would make the suite's sessions fail, and the suite's would block theirs.
Every test and every process it starts (they inherit the environment) gets one runtime folder
of its own for the run; a test that needs a folder of its own still sets BLIMP_RUNTIME_DIR.
"""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _own_runtime_dir(tmp_path_factory: pytest.TempPathFactory):
    previous = os.environ.get("BLIMP_RUNTIME_DIR")
    os.environ["BLIMP_RUNTIME_DIR"] = str(tmp_path_factory.mktemp("blimp-runtime"))
    yield
    if previous is None:
        os.environ.pop("BLIMP_RUNTIME_DIR", None)
    else:
        os.environ["BLIMP_RUNTIME_DIR"] = previous
