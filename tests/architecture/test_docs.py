"""docs/architecture.md is true: its import rules are the layer table's rendering, and every
repository path, file and module it names exists."""

from __future__ import annotations

import re
import subprocess
from itertools import product
from pathlib import Path

import pytest

from tests.architecture.layers import DOC, doc_section, markdown

REPO = Path(__file__).resolve().parents[2]
TEXT = (REPO / DOC).read_text()
TOP_LEVEL = ("schemas", "services", "dashboards", "lab", "tests", "deploy", "docs")
FILE_SUFFIXES = (".py", ".md", ".toml", ".json5", ".json", ".txt", ".sh", ".yml", ".png")


def test_the_rules_section_is_the_rendering_of_the_layer_table():
    assert doc_section(TEXT) == markdown(), (
        "docs/architecture.md is out of date: run python -m tests.architecture.layers")


def _expand(token: str) -> list[str]:
    """`a/{b,c}.py` -> [`a/b.py`, `a/c.py`]."""
    parts = re.split(r"\{([^{}]*)\}", token)
    choices = [[p] if i % 2 == 0 else p.split(",") for i, p in enumerate(parts)]
    return ["".join(c) for c in product(*choices)]


def named_paths(text: str) -> set[str]:
    """Repository paths in backticks: tokens under a top-level folder of the repository, or
    file names with a known suffix. Placeholders (`<service>`) and commands are not paths."""
    found: set[str] = set()
    for span in re.findall(r"`([^`]+)`", re.sub(r"```.*?```", "", text, flags=re.S)):
        for token in span.split():
            token = token.strip(".,;:()")
            if "<" in token or "$" in token or token.startswith(("/", "-", "http")):
                continue
            if token.split("/")[0] in TOP_LEVEL and "/" in token or token.endswith(FILE_SUFFIXES):
                found.update(_expand(token))
    return found


def named_modules(text: str) -> set[str]:
    """Dotted project module names in backticks (`services.plugins.PilotInputKind` names the
    module `services.plugins`)."""
    pattern = r"`((?:schemas|services|dashboards|lab|tests)(?:\.\w+)+)"
    return set(re.findall(pattern, re.sub(r"```.*?```", "", text, flags=re.S)))


def _tracked_names() -> set[str]:
    files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                           timeout=30, check=True).stdout.split()
    return {Path(f).name for f in files}


def test_the_path_finder_finds_what_the_page_names():
    sample = "`services/pilot/{inputs,mapping}.py` and `blimp/<id>/x`, `bus.py`, `lab/`"
    assert named_paths(sample) == {"services/pilot/inputs.py", "services/pilot/mapping.py",
                                   "bus.py", "lab/"}


@pytest.mark.parametrize("path", sorted(named_paths(TEXT)))
def test_every_path_the_page_names_exists(path: str):
    if "/" in path:
        assert list(REPO.glob(path.rstrip("/"))), f"{DOC} names {path}, which does not exist"
    else:  # a bare file name, in a sentence that says where: it must exist somewhere
        assert path in _tracked_names(), f"{DOC} names {path}, which no folder has"


@pytest.mark.parametrize("name", sorted(named_modules(TEXT)))
def test_every_module_the_page_names_exists(name: str):
    parts = name.split(".")
    for end in range(len(parts), 0, -1):  # the longest prefix that is a module or package
        base = REPO.joinpath(*parts[:end])
        if base.with_suffix(".py").is_file() or (base / "__init__.py").is_file():
            return
    pytest.fail(f"{DOC} names {name}, which is no module of the repository")
