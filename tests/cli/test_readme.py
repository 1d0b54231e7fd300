"""The README is true: every `blimp` command it names exists and answers `--help` with its usage,
every option it gives a command is one that command has, every repository path it names exists,
every `make` target it names is in the Makefile.

The README is parsed, not copied: code spans and the lines of code blocks are where it names
commands and paths. A README edit that names a command, option or file that is not there fails
here, whoever made it.
"""

from __future__ import annotations

import re
from functools import cache

import pytest
import typer.main
from typer.testing import CliRunner

from services.cli import app
from tests.helpers.procs import REPO

README = (REPO / "README.md").read_text()
TOP_LEVEL = ("schemas", "services", "dashboards", "deploy", "tests", "docs")
# `blimp WORDS`, ended by a shell separator, a box-drawing character or the next `blimp`.
MENTION = r"(?:^|[\s/])blimp ([^;&#\u2500-\u257f]+?)(?=\sblimp\s|[;&#\u2500-\u257f]|$)"
ROOT_FILES = ("Makefile", "docker-compose.yml", "pyproject.toml", "README.md", ".dockerignore")


def _code() -> list[str]:
    """Every code span and every line of every fenced code block of the README."""
    pieces: list[str] = []
    fenced = False
    for line in README.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if fenced:
            pieces.append(line)
        else:
            pieces.extend(re.findall(r"`([^`]+)`", line))
    return pieces


def _mentions() -> list[list[str]]:
    """The words after each `blimp ` in the README's code, up to a shell separator, a drawing's
    line or the next `blimp`."""
    found = []
    for piece in _code():
        for match in re.finditer(MENTION, piece.replace("\\|", "|")):
            found.append(match.group(1).split())
    return found


@cache
def _tree() -> typer.main.TyperGroup:
    return typer.main.get_command(app)  # type: ignore[return-value]


def _resolve(words: list[str]) -> list[tuple[tuple[str, ...], list[str]]]:
    """(command path, the words after it) for each command a mention names (`param get|set`
    names two); a first word that is no command gives ((word,), []) for the test to refuse."""
    group = _tree()
    first = words[0].strip("[]")
    if first not in group.commands:  # type: ignore[attr-defined]
        return [((first,), [])]
    command = group.commands[first]  # type: ignore[attr-defined]
    sub = getattr(command, "commands", None)
    if not sub:
        return [((first,), words[1:])]
    names = re.split(r"[|/]", words[1]) if len(words) > 1 else []
    return [((first, name), words[2:]) for name in names] or [((first,), [])]


def _options(words: list[str]) -> list[str]:
    """The long options among `words`: `[--json FILE]` -> --json, `--format=csv` -> --format."""
    options = []
    for word in words:
        for part in word.strip("[]()").split("|"):
            part = part.strip("[]()")
            if part.startswith("--") and len(part) > 2:
                options.append(part.split("=")[0].rstrip(".,:"))
    return options


def _named_commands() -> dict[tuple[str, ...], set[str]]:
    named: dict[tuple[str, ...], set[str]] = {}
    for words in _mentions():
        if not words or not re.match(r"^\[?[a-z]", words[0]):
            continue
        for path, rest in _resolve(words):
            named.setdefault(path, set()).update(_options(rest))
    return named


NAMED = _named_commands()


def test_the_readme_names_commands_at_all():
    assert {("sim",), ("pilot",), ("param", "get"), ("mavlink",)} <= set(NAMED), sorted(NAMED)


@cache
def _help(path: tuple[str, ...]) -> tuple[int, str]:
    result = CliRunner().invoke(app, [*path, "--help"], prog_name="blimp",
                                env={"COLUMNS": "200", "NO_COLOR": "1"},
                                terminal_width=200)
    return result.exit_code, result.output


@pytest.mark.parametrize("path", sorted(NAMED), ids=" ".join)
def test_every_command_the_readme_names_exists_and_answers_help(path):
    code, text = _help(path)
    assert code == 0, f"`blimp {' '.join(path)}` named in the README: {text[-500:]}"
    assert f"Usage: blimp {' '.join(path)} " in text, text
    assert "<bool>" not in text and "{" not in text.splitlines()[1], text  # a flag takes no value
    missing = sorted(o for o in NAMED[path] if not re.search(rf"{re.escape(o)}(?![\w-])", text))
    assert not missing, f"the README gives `blimp {' '.join(path)}` {missing}: not in its --help"


def test_every_command_of_the_cli_answers_help_with_its_own_usage():
    def leaves(group, prefix):  # noqa: ANN001, ANN202
        for name, command in group.commands.items():
            if getattr(command, "commands", None):
                yield from leaves(command, (*prefix, name))
            else:
                yield (*prefix, name)

    for path in leaves(_tree(), ()):
        code, text = _help(path)
        assert code == 0 and f"Usage: blimp {' '.join(path)}" in text, (path, text)
        assert "<bool>" not in text, (path, text)


def _paths() -> set[str]:
    paths = set()
    for piece in _code():
        for token in re.split(r"[\s=,()]+", piece):
            token = token.strip("[]'\"").rstrip(".,;:")
            token = token.split("::")[0]
            token = re.sub(r":\d+$", "", token)
            top = token.split("/")[0]
            placeholder = re.search(r"[<>*{}]|\.\.\.|\bN\b|FILE|DIR", token)
            if ((top in TOP_LEVEL and "/" in token) or token in ROOT_FILES) and not placeholder:
                paths.add(token)
    for target in re.findall(r"\]\(([^)#\s]+)", README):  # markdown links to repository files
        if not re.match(r"[a-z]+://", target):
            paths.add(target)
    return paths


def test_every_repository_path_the_readme_names_exists():
    paths = _paths()
    assert "deploy/maneuvers/default.txt" in paths and "docs/architecture.md" in paths
    missing = sorted(p for p in paths if not (REPO / p).exists())
    assert not missing, f"named in the README, not in the repository: {missing}"


def test_every_make_target_the_readme_names_is_in_the_makefile():
    targets = set(re.findall(r"^([a-z][\w-]*):", (REPO / "Makefile").read_text(), re.M))
    named = {m for piece in _code() for m in re.findall(r"(?:^|\s)make ([a-z][\w-]*)", piece)}
    assert {"sim", "test"} <= named
    assert named <= targets, sorted(named - targets)
