"""Installs that fit the machine: the extras' contents, and a missing extra named in one line."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import pytest

from services.common.extras import (
    EXTRA_OF_MODULE,
    MissingExtraError,
    missing_extra_message,
    require,
)
from tests.helpers.procs import REPO, env

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())


def _names(requirements: list[str]) -> set[str]:
    return {r.split(">")[0].split("<")[0].split("=")[0].split("[")[0].strip() for r in requirements}


def _extra(name: str) -> set[str]:
    return _names(PYPROJECT["project"]["optional-dependencies"][name])


def _dists_of(extra: str) -> set[str]:
    """The distributions the code's import guard says belong to `extra` (direct or not)."""
    return {dist.split(" ")[0] for owner, dist in EXTRA_OF_MODULE.values() if owner == extra}


def test_every_guarded_import_names_a_distribution_its_extra_installs():
    # The code's map (module -> extra, distribution) against pyproject: a module moved to
    # another extra, or a distribution renamed, fails here.
    for module, (extra, dist) in EXTRA_OF_MODULE.items():
        # "pyarrow (with rerun-sdk)": installed by the distribution named after "with"
        installer = dist.split("(with ", 1)[1].rstrip(")") if "(with " in dist else dist
        assert installer.split(" ")[0] in _extra(extra), (module, extra, dist)


def test_core_and_vehicle_install_nothing_of_the_ground_station():
    core = _names(PYPROJECT["project"]["dependencies"])
    ground = _dists_of("ground")
    assert ground and not (core | _extra("vehicle")) & ground
    assert _dists_of("vehicle") <= _extra("vehicle")


def test_dev_pulls_both_extras():
    # `make sim` / `make test` install `.[dev]`: everything must be there.
    assert "blimp-assist[vehicle,ground]" in PYPROJECT["project"]["optional-dependencies"]["dev"]


def test_message_names_command_and_extra():
    message = missing_extra_message(ModuleNotFoundError(name="rerun.blueprint"), "telemetry")
    assert message == ("blimp telemetry needs the 'ground' extra (rerun-sdk is not installed): "
                       "pip install 'blimp-assist[ground]'")
    assert missing_extra_message(ModuleNotFoundError(name="nosuchmodule"), "x") is None
    assert "'vehicle' extra" in missing_extra_message(ModuleNotFoundError(name="smbus2"))


def test_require_raises_one_line():
    with pytest.raises(MissingExtraError, match=r"^blimp x needs the 'ground' extra"):
        EXTRA_OF_MODULE["_blimp_test_absent"] = ("ground", "absent-dist")
        try:
            require("_blimp_test_absent", "x")
        finally:
            del EXTRA_OF_MODULE["_blimp_test_absent"]


# Run the real CLI as if the ground extra were not installed: a meta-path hook refuses its
# modules, exactly as a `pip install .[vehicle]` venv would (that venv itself is measured in the
# README's size table).
BLOCKED_RUN = """
import sys
class Absent:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, Absent())
sys.argv = ['blimp', *{argv!r}]
from services.cli import main
main()
"""


@pytest.mark.timeout(60)
@pytest.mark.parametrize("argv,extra", [
    (["telemetry"], "ground"),
    (["replay", "x.rrd"], "ground"),
    (["sim-plots", "/nonexistent/out"], "ground"),
    (["pilot", "--input", "joystick"], "ground"),
    (["bench", "--quick"], "ground"),
], ids=lambda v: v[0] if isinstance(v, list) else v)
def test_command_without_its_extra_says_which(argv, extra, tmp_path):
    blocked = {"rerun", "pygame", "matplotlib", "datafusion", "pyarrow"}
    code = BLOCKED_RUN.format(blocked=blocked, argv=argv)
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env(),
                            capture_output=True, text=True, timeout=45, stdin=subprocess.DEVNULL)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: blimp {argv[0]} needs the '{extra}'"), (
        result.stderr)
