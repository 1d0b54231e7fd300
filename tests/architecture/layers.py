"""The import rules of the repository as data, and an AST scanner that checks a tree against them.

The rules (docs/architecture.md says why):
- Pure modules (the control law and its parts, the physics, stick mapping and the synthetic
  pilots, the experiment's metrics, the vehicle parameters, every schema) import no transport, no
  viewer, no clock, no threads, no processes, no environment, not even through another project
  module: their imports are followed through the whole project graph.
- Only the bus (and the Zenoh config builder beside it) imports zenoh; every shell goes through
  the `Bus` protocol.
- Only the dashboards, the telemetry service (and its benchmark) and the experiment's report
  writer import rerun.
- `schemas/` imports nothing from `services/` or `dashboards/`.
- `dashboards/` imports nothing from `services/` except the vehicle geometry.
- Every module that is not empty opens with a docstring saying what it is.

Imports are read from the AST (`import x`, `from x import y`, relative imports, and
`importlib.import_module("x")` / `__import__("x")` with a constant name), wherever they appear
(a lazy import inside a function counts). The scanner takes the tree's root, so a unit test can
point it at a synthetic tree and see a violation reported.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path

PACKAGES = ("schemas", "services", "dashboards", "lab")

PURE = (
    "schemas/*.py",
    "services/common/vehicle.py",
    "services/common/timeouts.py",  # the services' timeouts and their order, read by all three
    "services/controller/*.py",
    "services/controller/laws/*.py",
    "services/driver/physics/*.py",
    "lab/physics/batch.py",
    "lab/physics/scenarios.py",
    "services/pilot/mapping.py",
    "services/pilot/script.py",
    "lab/pilots/synthetic.py",
    "lab/pilots/scene.py",
    "lab/pilots/participants.py",
    "services/pilot/inputs.py",
    "lab/pilots/neuromuscular.py",
    "lab/pilots/perception.py",
    "lab/pilots/kinds.py",
    "lab/experiment/metrics.py",
    "lab/experiment/flightlog.py",
    "lab/experiment/signals.py",
    "lab/experiment/window_measures.py",
    "lab/experiment/targets.py",
)
NOT_PURE = (
    "services/controller/service.py",  # the controller's shell
    "lab/physics/plots.py",  # a script (argv, matplotlib files) for docs/img
)
PURE_FORBIDDEN = frozenset({
    "zenoh", "rerun", "time", "datetime", "threading", "asyncio", "multiprocessing",
    "concurrent", "socket", "subprocess", "signal", "os", "sys", "pygame",
})
"""Roots a pure module may not import, directly or through project modules. `os` and `sys` are
the environment and the process. `random` is allowed for seeded `random.Random(seed)` instances
only: its module-level functions share one unseeded global state (checked separately)."""
KNOWN: dict[str, str] = {}
"""Violations that exist on main today, with the reason and who fixes them. The test fails when
one of them is fixed and still listed here, so the list only shrinks."""

ZENOH_ALLOWED = (
    "services/common/bus.py",  # the one transport: ZenohBus implements the Bus protocol
    "services/common/zenoh_config.py",  # builds zenoh.Config from the layered settings
    "lab/bench/raw_echo.py",  # the raw zenoh baseline the bench compares the bus with
    "lab/measure/big_payload_rss.py",  # a bare zenoh subscriber, the baseline the bus is held to
)
RERUN_ALLOWED = (
    "dashboards/*.py",  # the blueprint, the entity map, recording, export
    "lab/screenshot.py",  # renders a recording headless
    "services/telemetry/service.py",  # the one process that streams to a viewer
    "lab/bench/telemetry.py",  # measures the telemetry's logging cost
    "lab/experiment/report.py",  # writes an experiment's flights as a .rrd
)
DASHBOARDS_MAY_USE = ("services.common.vehicle",)  # the motor geometry drawn in 3D


@dataclass(frozen=True)
class Module:
    name: str
    path: Path
    rel: str
    imports: frozenset[str]
    global_random: frozenset[str]
    """Module-level `random` functions used (`random.random`, `from random import uniform`)."""


def _module_name(rel: Path) -> str:
    parts = list(rel.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(tree: ast.AST, name: str, is_package: bool) -> set[str]:
    package = name if is_package else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            out.add(module)
            out.update(f"{module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Call) and node.args:
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            first = node.args[0]
            if called in ("import_module", "__import__") and isinstance(first, ast.Constant) \
                    and isinstance(first.value, str):
                out.add(first.value)
    return out


def _global_random(tree: ast.AST) -> set[str]:
    used: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                and node.value.id == "random" and node.attr != "Random":
            used.add(node.attr)
        elif isinstance(node, ast.ImportFrom) and node.module == "random" and not node.level:
            used.update(a.name for a in node.names if a.name != "Random")
    return used


def scan(root: Path) -> dict[str, Module]:
    """Every module of the project packages under `root`, by dotted name."""
    modules: dict[str, Module] = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root)
            name = _module_name(rel)
            tree = ast.parse(path.read_text(), filename=str(path))
            modules[name] = Module(name, path, rel.as_posix(),
                                   frozenset(_imports(tree, name, path.name == "__init__.py")),
                                   frozenset(_global_random(tree)))
    return modules


def _roots(module: Module) -> set[str]:
    return {imported.split(".")[0] for imported in module.imports}


def _matches(rel: str, patterns: tuple[str, ...]) -> bool:
    return any(fnmatch(rel, pattern) for pattern in patterns)


def pure_modules(modules: dict[str, Module]) -> list[Module]:
    return [m for m in modules.values()
            if _matches(m.rel, PURE) and not _matches(m.rel, NOT_PURE)]


def _project_deps(module: Module, modules: dict[str, Module]) -> set[str]:
    deps = {imported for imported in module.imports if imported in modules}
    # importing a.b.c runs a/__init__ and a/b/__init__ too
    for dep in list(deps) + [module.name]:
        parts = dep.split(".")
        deps.update(".".join(parts[:i]) for i in range(1, len(parts))
                    if ".".join(parts[:i]) in modules)
    deps.discard(module.name)
    return deps


def _forbidden_chain(start: Module, modules: dict[str, Module]) -> str | None:
    """'a -> b -> zenoh' for the first forbidden import reachable from `start`, else None."""
    seen = {start.name}
    frontier: list[tuple[Module, list[str]]] = [(start, [start.name])]
    while frontier:
        module, chain = frontier.pop(0)
        bad = sorted(_roots(module) & PURE_FORBIDDEN)
        if bad:
            return " -> ".join([*chain, bad[0]])
        for dep in sorted(_project_deps(module, modules)):
            if dep not in seen:
                seen.add(dep)
                frontier.append((modules[dep], [*chain, dep]))
    return None


def violations(root: Path) -> list[str]:
    """Every broken rule in the tree at `root`, one line each (empty: the layering holds)."""
    modules = scan(root)
    found: list[str] = []
    for module in pure_modules(modules):
        chain = _forbidden_chain(module, modules)
        if chain:
            found.append(f"{module.rel}: pure module reaches a forbidden import: {chain}")
        if module.global_random:
            found.append(f"{module.rel}: pure module uses the global random state "
                         f"(random.{sorted(module.global_random)[0]}); use random.Random(seed)")
    for module in modules.values():
        source = module.path.read_text()
        doc = ast.get_docstring(ast.parse(source))
        if source.strip() and not (doc and doc.strip()):
            found.append(f"{module.rel}: no module docstring saying what it is")
        roots = _roots(module)
        if "zenoh" in roots and not _matches(module.rel, ZENOH_ALLOWED):
            found.append(f"{module.rel}: imports zenoh (only {', '.join(ZENOH_ALLOWED)} may; "
                         "use the Bus protocol)")
        if "rerun" in roots and not _matches(module.rel, RERUN_ALLOWED):
            found.append(f"{module.rel}: imports rerun (only the dashboards, telemetry and the "
                         "experiment report may)")
        if module.rel.startswith("schemas/"):
            bad = sorted(d for d in module.imports if d.split(".")[0] in ("services", "dashboards"))
            if bad:
                found.append(f"{module.rel}: a schema imports {bad[0]}")
        if module.rel.startswith("dashboards/"):
            bad = sorted(d for d in module.imports if d.split(".")[0] == "services"
                         and not any(d == ok or d.startswith(ok + ".")
                                     for ok in DASHBOARDS_MAY_USE))
            if bad:
                found.append(f"{module.rel}: the dashboards import {bad[0]}")
    return found
