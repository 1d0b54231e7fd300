"""Product and lab are two distributions: the product's wheel (what `pip install ".[vehicle]"` and
`".[ground]"` install) carries no lab code, the lab's wheel carries only the lab and adds to the
product through the product's entry-point groups, and the product's commands run with no lab.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest
import typer

from services import plugins
from tests.architecture.layers import LAB_PACKAGES, PRODUCT_PACKAGES, scan
from tests.helpers.procs import REPO, env, tracked_copy

LAB_PYPROJECT = tomllib.loads((REPO / "lab" / "pyproject.toml").read_text())


def _wheel(source: Path, out: Path, pattern: str) -> zipfile.ZipFile:
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(out), str(source)],
        capture_output=True, text=True, timeout=200, stdin=subprocess.DEVNULL,
    )
    assert build.returncode == 0, build.stderr
    (wheel,) = out.glob(pattern)
    return zipfile.ZipFile(wheel)


@pytest.fixture(scope="module")
def wheels(tmp_path_factory: pytest.TempPathFactory) -> dict[str, zipfile.ZipFile]:
    tmp = tmp_path_factory.mktemp("wheels")
    source = tracked_copy(tmp / "source")
    return {"product": _wheel(source, tmp, "blimp_assist-*.whl"),
            "lab": _wheel(source / "lab", tmp, "blimp_lab-*.whl")}


def _modules_of(packages: tuple[str, ...]) -> set[str]:
    return {m.rel for m in scan(REPO).values() if m.rel.split("/")[0] in packages}


@pytest.mark.timeout(600)
def test_the_product_wheel_is_every_product_module_and_no_lab_code(wheels):
    names = wheels["product"].namelist()
    assert {n.split("/")[0] for n in names if "dist-info" not in n} == set(PRODUCT_PACKAGES)
    assert {n for n in names if n.endswith(".py")} == _modules_of(PRODUCT_PACKAGES)


@pytest.mark.timeout(600)
def test_the_lab_wheel_is_the_lab_and_declares_its_plugins(wheels):
    names = wheels["lab"].namelist()
    assert {n for n in names if n.endswith(".py")} == _modules_of(LAB_PACKAGES)
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    text = wheels["lab"].read(entry_points).decode()
    assert f"[{plugins.COMMANDS_GROUP}]" in text and f"[{plugins.PILOT_INPUTS_GROUP}]" in text


def test_the_lab_package_list_is_every_lab_package():
    listed = set(LAB_PYPROJECT["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "lab").rglob("__init__.py")
             if "build" not in p.parts}
    assert listed == found


def test_the_lab_plugins_load_as_the_product_expects():
    groups = LAB_PYPROJECT["project"]["entry-points"]
    (command_entry,) = groups[plugins.COMMANDS_GROUP].values()
    assert callable(EntryPoint("lab", command_entry, plugins.COMMANDS_GROUP).load())
    for name, value in groups[plugins.PILOT_INPUTS_GROUP].items():
        kind = EntryPoint(name, value, plugins.PILOT_INPUTS_GROUP).load()
        assert isinstance(kind, plugins.PilotInputKind), name
        assert name not in plugins.PRODUCT_INPUTS


# --- the plugin point itself, with entry points made up for the test ----------------------------

def _with_entry_points(monkeypatch: pytest.MonkeyPatch, group: str, entries: dict[str, str]):
    found = [EntryPoint(name, value, group) for name, value in entries.items()]
    monkeypatch.setattr(plugins, "entry_points",
                        lambda group=None: [e for e in found if e.group == group])


def _adds_topics_and_extra(app: typer.Typer) -> None:
    app.command("topics")(lambda: None)  # the product's: refused
    app.command("extra")(lambda: None)


def _raises(app: typer.Typer) -> None:
    raise RuntimeError("broken plugin")


def test_a_plugin_adds_commands_but_cannot_take_a_product_command(monkeypatch, capsys):
    _with_entry_points(monkeypatch, plugins.COMMANDS_GROUP, {
        "good": f"{__name__}:_adds_topics_and_extra",
        "broken": f"{__name__}:_raises",
        "missing": "no_such_module_anywhere:register",
    })
    app = typer.Typer()
    app.command("topics")(lambda: None)
    assert plugins.register_commands(app) == ["extra"]
    err = capsys.readouterr().err
    assert "command 'topics' refused" in err
    assert "plugin broken commands not registered: RuntimeError: broken plugin" in err
    assert "plugin missing (no_such_module_anywhere:register) not loaded" in err


NOT_A_KIND = object()


def test_a_pilot_input_must_be_a_kind_and_not_a_product_name(monkeypatch, capsys):
    _with_entry_points(monkeypatch, plugins.PILOT_INPUTS_GROUP, {
        "synthetic": "lab.pilots.synthetic_source:SYNTHETIC",
        "keyboard": "lab.pilots.synthetic_source:SYNTHETIC",
        "odd": f"{__name__}:NOT_A_KIND",
    })
    plugins.pilot_inputs.cache_clear()
    try:
        assert list(plugins.pilot_inputs()) == ["synthetic"]
        assert plugins.input_usage().endswith("joystick[:DEVICE] or synthetic[:N]")
    finally:
        plugins.pilot_inputs.cache_clear()
    err = capsys.readouterr().err
    assert "'keyboard' refused" in err and "'odd' refused" in err


# --- the product with no lab installed ---------------------------------------------------------

NO_LAB = """
import importlib.metadata, sys
class NoLab:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] == 'lab':
            raise ModuleNotFoundError("the lab is not installed", name=name)
        return None
sys.meta_path.insert(0, NoLab())
real = importlib.metadata.entry_points
importlib.metadata.entry_points = lambda **kw: [] if kw.get('group', '').startswith('blimp.') \\
    else real(**kw)
sys.argv = ['blimp', *{argv!r}]
from services.cli import main
main()
"""


def _product_only(tmp_path: Path, *argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", NO_LAB.format(argv=list(argv))], cwd=tmp_path,
                          env={**env(), "PYTHONPATH": str(REPO)}, capture_output=True, text=True,
                          timeout=60, stdin=subprocess.DEVNULL)


@pytest.mark.timeout(120)
def test_the_product_cli_has_its_commands_and_none_of_the_lab_without_it(tmp_path):
    result = _product_only(tmp_path, "--help")
    assert result.returncode == 0, result.stderr
    for command in ("driver", "controller", "pilot", "telemetry", "sim", "replay", "mavlink"):
        assert f" {command} " in result.stdout, command
    for command in ("experiment", "bench", "sim-plots", "dashboard"):
        assert f" {command} " not in result.stdout, command
    refused = _product_only(tmp_path, "sim", "--pilot", "synthetic:1")
    assert refused.returncode == 2
    assert refused.stderr.strip() == ("error: --pilot 'synthetic:1': use script:FILE, keyboard "
                                      "or joystick[:DEVICE]"), refused.stderr
