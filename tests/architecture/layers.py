"""The import rules of the repository as data, and an AST scanner that checks a tree against them.

This module is the one place the rules live: `violations` checks a tree against them, `cycles`
finds import cycles, and `markdown` renders them as the table of docs/architecture.md (a test
keeps that section equal to the rendering). The rules:
- The product (`schemas/`, `services/`, `dashboards/`) never imports the lab (`lab/`); the lab
  imports the product and adds to it only through the product's plugin point
  (`services/plugins.py`). Nothing outside `tests/` imports `tests`.
- Pure modules (the control law and its parts, the physics, stick mapping, the synthetic pilots,
  the experiment's metrics, the vehicle parameters, every schema, ...) import no transport, no
  viewer, no clock, no threads, no processes, no environment, no terminal, not even through
  another project module: their imports are followed through the whole project graph.
- Only the bus (and the Zenoh config builder beside it) and two raw baselines of the lab import
  zenoh; every shell goes through the `Bus` protocol.
- Only the modules listed in `RERUN_ALLOWED` import rerun.
- `schemas/` imports nothing from `services/`, `dashboards/` or `lab/`.
- `dashboards/` imports nothing from `services/` except the vehicle geometry.
- No import cycles between modules.
- Every module that is not empty opens with a docstring saying what it is.

Imports are read from the AST (`import x`, `from x import y`, relative imports, and
`importlib.import_module("x")` / `__import__("x")` with a constant name), wherever they appear
(a lazy import inside a function counts). The scanner takes the tree's root, so a unit test can
point it at a synthetic tree and see a violation reported.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path

PRODUCT_PACKAGES = ("schemas", "services", "dashboards")
"""What runs on the vehicle and the ground station: the `blimp-assist` distribution."""
LAB_PACKAGES = ("lab",)
"""Experiments, benchmarks, synthetic pilots, demos, emulations, measurement tools: `blimp-lab`."""
PACKAGES = PRODUCT_PACKAGES + LAB_PACKAGES

PURE = (
    "schemas/*.py",
    "services/common/vehicle.py",
    "services/common/stream_follow.py",  # the stream bounds the controller and driver follow by
    "services/common/timeouts.py",  # the services' timeouts and their order, read by all three
    "services/controller/*.py",
    "services/controller/laws/*.py",
    "services/driver/physics/*.py",
    "services/driver/plant.py",
    "services/pilot/inputs.py",
    "services/pilot/mapping.py",
    "services/pilot/ring.py",
    "services/pilot/script.py",
    "services/mavlink/link.py",
    "services/mavlink/messages.py",
    "services/mavlink/modes.py",
    "services/mavlink/params.py",
    "services/mavlink/sticks.py",
    "services/mavlink/rates.py",
    "services/mavlink/bridge_params.py",
    "services/mavlink/peers.py",
    "services/telemetry/config.py",
    "dashboards/frames.py",
    "lab/closed_loop.py",
    "lab/physics/batch.py",
    "lab/physics/scenarios.py",
    "lab/pilots/kinds.py",
    "lab/pilots/neuromuscular.py",
    "lab/pilots/participants.py",
    "lab/pilots/perception.py",
    "lab/pilots/scene.py",
    "lab/pilots/synthetic.py",
    "lab/experiment/flightlog.py",
    "lab/experiment/metrics.py",
    "lab/experiment/signals.py",
    "lab/experiment/targets.py",
    "lab/experiment/window_measures.py",
    "lab/telemetry/synthetic.py",
)
NOT_PURE = (
    "services/controller/service.py",  # the controller's shell
)
PURE_FORBIDDEN = frozenset({
    "zenoh", "rerun", "time", "datetime", "threading", "asyncio", "multiprocessing",
    "concurrent", "socket", "subprocess", "signal", "os", "sys", "pygame", "termios",
})
"""Roots a pure module may not import, directly or through project modules. `os` and `sys` are
the environment and the process, `termios` the terminal. `random` is allowed for seeded
`random.Random(seed)` instances only: its module-level functions share one unseeded global
state (checked separately)."""
KNOWN: dict[str, str] = {}
"""Violations that exist on main today, with the reason and who fixes them. The test fails when
one of them is fixed and still listed here, so the list only shrinks."""

ZENOH_ALLOWED: dict[str, str] = {
    "services/common/bus.py": "the one transport: ZenohBus implements the Bus protocol",
    "services/common/zenoh_config.py": "builds zenoh.Config from the layered settings",
    "lab/bench/raw_echo.py": "the raw zenoh baseline the bench compares the bus with",
    "lab/measure/big_payload_rss.py": "a bare zenoh subscriber, the baseline the bus is held to",
}
RERUN_ALLOWED: dict[str, str] = {
    "dashboards/*.py": "the blueprint, the entity map, recording, export",
    "services/telemetry/service.py": "the one process that streams to a viewer",
    "lab/screenshot.py": "renders a recording headless",
    "lab/bench/telemetry.py": "measures the telemetry's logging cost",
    "lab/experiment/report.py": "writes an experiment's flights as a .rrd",
}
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
            if any(part == "build" or part.endswith(".egg-info") for part in rel.parts):
                continue  # a wheel build's copy, not a module of the tree
            name = _module_name(rel)
            tree = ast.parse(path.read_text(), filename=str(path))
            modules[name] = Module(name, path, rel.as_posix(),
                                   frozenset(_imports(tree, name, path.name == "__init__.py")),
                                   frozenset(_global_random(tree)))
    return modules


def _roots(module: Module) -> set[str]:
    return {imported.split(".")[0] for imported in module.imports}


def _matches(rel: str, patterns: Iterable[str]) -> bool:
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
            found.append(f"{module.rel}: imports rerun (only {', '.join(RERUN_ALLOWED)} may)")
        if module.rel.split("/")[0] in PRODUCT_PACKAGES:
            bad = sorted(d for d in module.imports if d.split(".")[0] in LAB_PACKAGES)
            if bad:
                found.append(f"{module.rel}: the product imports the lab ({bad[0]}); "
                             "add to the product through services/plugins.py")
        if "tests" in roots:
            found.append(f"{module.rel}: imports the tests "
                         f"({sorted(d for d in module.imports if d.split('.')[0] == 'tests')[0]})")
        if module.rel.startswith("schemas/"):
            bad = sorted(d for d in module.imports
                         if d.split(".")[0] in ("services", "dashboards", *LAB_PACKAGES))
            if bad:
                found.append(f"{module.rel}: a schema imports {bad[0]}")
        if module.rel.startswith("dashboards/"):
            bad = sorted(d for d in module.imports if d.split(".")[0] == "services"
                         and not any(d == ok or d.startswith(ok + ".")
                                     for ok in DASHBOARDS_MAY_USE))
            if bad:
                found.append(f"{module.rel}: the dashboards import {bad[0]}")
    for cycle in cycles(modules):
        first = modules[cycle[0]].rel
        found.append(f"{first}: import cycle: {' -> '.join([*cycle, cycle[0]])}")
    return found


def _direct_deps(module: Module, modules: dict[str, Module]) -> set[str]:
    """The project modules `module` names in an import (a package counts as its __init__), but
    not its own packages: `from lab.bench import raw_echo` in lab/bench/latency.py names the
    package it is part of, which Python has always started importing first."""
    parts = module.name.split(".")
    ancestors = {".".join(parts[:i]) for i in range(1, len(parts))}
    deps = {imported for imported in module.imports if imported in modules}
    return deps - ancestors - {module.name}


def cycles(modules: dict[str, Module]) -> list[list[str]]:
    """Every import cycle: the strongly connected components of more than one module (Tarjan),
    each as a path through the component, starting at its smallest name. Lazy imports count
    (a cycle broken only by deferring one import is still two modules that need each other)."""
    graph = {name: sorted(_direct_deps(m, modules)) for name, m in modules.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(start: str) -> None:  # iterative Tarjan: the graph is a few hundred modules deep
        work = [(start, iter(graph[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph[child])))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component: list[str] = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    components.append(component)

    for name in sorted(graph):
        if name not in index:
            visit(name)
    return sorted(_cycle_path(sorted(c), graph) for c in components)


def _cycle_path(component: list[str], graph: dict[str, list[str]]) -> list[str]:
    """A shortest cycle through the component's first module (breadth-first), for the message."""
    members = set(component)
    start = component[0]
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following: list[str] = []
        for node in frontier:
            for child in graph[node]:
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return path[::-1]
                if child in members and child not in previous:
                    previous[child] = node
                    following.append(child)
        frontier = following
    return component


# --- the rules as docs/architecture.md shows them ----------------------------------------------

DOC = "docs/architecture.md"
BEGIN = ("<!-- begin: rendered from tests/architecture/layers.py "
         "(python -m tests.architecture.layers) -->")
END = "<!-- end: rendered from tests/architecture/layers.py -->"


def _code(items: Iterable[str]) -> str:
    return ", ".join(f"`{item}`" for item in items)


def _listed(table: dict[str, str]) -> str:
    return "; ".join(f"`{path}` ({reason})" for path, reason in table.items())


def markdown() -> str:
    """The rules as the table of docs/architecture.md, rendered from the data above."""
    product = _code(f"{p}/" for p in PRODUCT_PACKAGES)
    lab = _code(f"{p}/" for p in LAB_PACKAGES)
    rows = [
        ("the product never imports the lab",
         f"{product} import nothing from {lab}, not even lazily; the lab imports the product "
         "and adds commands and pilot inputs only through its plugin point, "
         "`services/plugins.py`"),
        ("nothing imports the tests", "no module outside `tests/` imports `tests`"),
        ("pure modules",
         f"{_code(PURE)} (but not {_code(NOT_PURE)}) import none of "
         f"{_code(sorted(PURE_FORBIDDEN))}, directly or through any project module they "
         "import; `random` only as a seeded `random.Random(seed)`"),
        ("zenoh", f"imported only by {_listed(ZENOH_ALLOWED)}; every other module goes "
                  "through the `Bus` protocol"),
        ("rerun", f"imported only by {_listed(RERUN_ALLOWED)}"),
        ("schemas", "`schemas/` imports nothing from `services/`, `dashboards/` or `lab/`"),
        ("dashboards", "`dashboards/` imports from `services/` only "
                       f"{_code(DASHBOARDS_MAY_USE)}"),
        ("no import cycles", "no two modules import each other, directly or round a longer "
                             "loop, lazy imports included (a module may import its own package)"),
        ("docstrings", "every module that is not empty opens with a docstring saying what it is"),
        ("known exceptions", _listed(KNOWN) if KNOWN else "none"),
    ]
    lines = [BEGIN, "| rule | what it says |", "|---|---|"]
    lines += [f"| {rule} | {says} |" for rule, says in rows]
    lines.append(END)
    return "\n".join(lines)


def doc_section(text: str) -> str:
    """The rendered section of a docs/architecture.md text (markers included)."""
    start, end = text.index(BEGIN), text.index(END) + len(END)
    return text[start:end]


if __name__ == "__main__":  # rewrite the section of docs/architecture.md from the data
    doc = Path(__file__).resolve().parents[2] / DOC
    text = doc.read_text()
    doc.write_text(text.replace(doc_section(text), markdown()))
    print(doc)
