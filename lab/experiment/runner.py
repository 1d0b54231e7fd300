"""The experiment's commands: what `blimp experiment crossing` and `tradeoff` do once their
arguments are parsed (the CLI only parses and validates): fly (flights.py), measure, report,
with a progress display and the machine's load.
"""

from __future__ import annotations

import os
import shlex
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from lab.experiment.crossing import CrossingConfig
from lab.experiment.flights import (  # noqa: F401  (re-exported: the commands' one entry)
    FLIGHT_DEFINING,
    FlightJob,
    ManoeuvreResults,
    ReuseError,
    _fly_one,
    _map,
    crossing_jobs,
    flight_key,
    manoeuvre_jobs,
    reusable_runs,
    run_experiment,
    run_manoeuvres,
)
from lab.experiment.metrics import RunMetrics
from lab.experiment.variants import pick_candidate


def machine_load() -> str:
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return "unknown"
    return f"load average {one:.1f} / {five:.1f} / {fifteen:.1f} on {os.cpu_count()} cores"


class _Lines:
    """Progress as plain lines (every 5 %) when the output is not a terminal (logs, CI)."""

    def __init__(self, total: int, title: str) -> None:
        self.total, self.title, self.done = total, title, 0
        self.started = time.monotonic()

    def __enter__(self) -> _Lines:
        return self

    def __exit__(self, *_exc: object) -> None:
        return None

    def advance(self, name: str) -> None:
        self.done += 1
        step = max(1, self.total // 20)
        if self.done % step == 0 or self.done == self.total:
            print(f"{self.title}: {self.done}/{self.total} ({name}) after "
                  f"{time.monotonic() - self.started:.0f} s", flush=True)


def _progress_bar(total: int, title: str):  # noqa: ANN202 - a rich Progress context
    import sys

    if not sys.stdout.isatty():
        lines = _Lines(total, title)
        return lines, lines.advance
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    columns = (TextColumn(f"[bold]{title}[/]"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TextColumn("{task.description}"))
    bar = Progress(*columns, transient=False)
    task = bar.add_task("", total=total)

    def advance(name: str) -> None:
        bar.update(task, description=name)
        bar.advance(task)

    return bar, advance


@dataclass(frozen=True)
class CrossingRequest:
    """A parsed and validated `blimp experiment crossing`."""

    config: CrossingConfig
    out: Path
    transport: str = "inprocess"
    rerun: bool = False
    manoeuvres: bool = True
    manoeuvre_seeds: int = 3
    manoeuvre_modes: tuple[str, ...] | None = None
    jobs: int = 1
    candidate: str | None = None
    argv: tuple[str, ...] = ()
    cache_dir: Path | None = None


def crossing_command(request: CrossingRequest, echo: Callable[[str], None]) -> int:
    """Fly everything the request asks for, write the results, echo the targets; exit code."""
    from lab.experiment.report import plot_rates, write_rerun, write_tables

    cfg = request.config
    command = " ".join(shlex.quote(a) for a in ("blimp", "experiment", "crossing", *request.argv))
    started = time.monotonic()
    load_before = machine_load()
    jobs = request.jobs if request.transport == "inprocess" else 1
    total = len(crossing_jobs(cfg))
    cached = 0 if request.cache_dir is None else sum(
        (request.cache_dir / f"{flight_key(cfg, j, request.transport)}.json").is_file()
        for j in crossing_jobs(cfg))
    bar, advance = _progress_bar(total, "crossing")
    with bar:
        runs, logs = run_experiment(cfg, request.transport, advance,
                                    keep_logs=True if request.rerun else "seed0", jobs=jobs,
                                    cache_dir=request.cache_dir)
    if request.rerun:
        for log in logs:
            write_rerun(request.out / "runs" / f"{log.name}.rrd", log)
    turns = sweeps = None
    if request.manoeuvres:
        n = len(manoeuvre_jobs(cfg, request.manoeuvre_seeds, request.manoeuvre_modes))
        bar, advance = _progress_bar(n, "manoeuvres")
        with bar:
            results = run_manoeuvres(cfg, request.manoeuvre_seeds, advance, jobs=jobs,
                                     modes=request.manoeuvre_modes,
                                     cache_dir=request.cache_dir)
        turns, sweeps = results.summaries()
    wall = time.monotonic() - started
    load = f"{load_before} at the start, {machine_load()} at the end"
    if cached:
        load += (f"; {cached} of the {total} crossing flights were read from the cache "
                 f"{request.cache_dir} (flown earlier by the same code; the wall time is this "
                 "run's only)")
    candidate = pick_candidate(cfg.modes, request.candidate)
    agg = write_tables(request.out, cfg, runs, request.transport, command, wall, turns, sweeps,
                       candidate=candidate, load=load)
    plot_rates(request.out, logs)
    for kind, block in agg["kinds"].items():
        for t in block["targets"]:
            value = "-" if t["measured"] is None else f"{t['measured']:.3f}"
            echo(f"{kind:<22} {t['status']:<6} {t['name']}: {value} (goal {t['target']})")
    echo(f"wrote {request.out}/metrics.md, metrics.csv, metrics.json and the figures: "
         f"{len(runs)} flights in {wall:.0f} s ({load})")
    return 0


@dataclass(frozen=True)
class TradeoffRequest:
    """A parsed, validated `blimp experiment tradeoff` (config.modes is replaced by the sweep)."""

    config: CrossingConfig
    out: Path
    jobs: int = 1
    argv: tuple[str, ...] = ()
    labels: tuple[str, ...] | None = None
    """Only these sweep points (None: all)."""
    reuse: tuple[Path, ...] = ()
    """Results files (metrics.json, tradeoff.json) whose identical flights need not be flown."""
    cache_dir: Path | None = None


def tradeoff_command(request: TradeoffRequest, echo: Callable[[str], None]) -> int:
    """Fly the sweep's crossing flights, write tradeoff.md/csv/json/png; exit code."""
    from lab.experiment import tradeoff

    points = [p for p in tradeoff.default_sweep()
              if request.labels is None or p.label in request.labels]
    cfg = request.config.model_copy(update={"modes": tuple(p.label for p in points)})
    command = " ".join(shlex.quote(a) for a in ("blimp", "experiment", "tradeoff", *request.argv))
    started = time.monotonic()
    load_before = machine_load()
    known = reusable_runs(cfg, request.reuse)
    cached = 0 if request.cache_dir is None else sum(
        (request.cache_dir / f"{flight_key(cfg, j, 'inprocess')}.json").is_file()
        for j in crossing_jobs(cfg))
    todo = [j for j in crossing_jobs(cfg)
            if (j.pilot_kind, j.participant, j.seed, j.label) not in known]
    flown: dict[tuple, RunMetrics] = {}
    bar, advance = _progress_bar(len(todo), "trade-off")
    with bar:
        for job, (metrics, _log) in zip(todo, _map(
                _fly_one, [(cfg, j, "inprocess", False, request.cache_dir) for j in todo],
                request.jobs,
                [j.name for j in todo], advance), strict=True):
            flown[(job.pilot_kind, job.participant, job.seed, job.label)] = metrics
    runs = [flown.get(key) or known[key] for key in (
        (j.pilot_kind, j.participant, j.seed, j.label) for j in crossing_jobs(cfg))]
    wall = time.monotonic() - started
    echo(f"{len(todo)} flights run ({cached} of all {len(runs)} read from the cache), "
         f"{len(runs) - len(todo)} reused from --reuse files")
    load = f"{load_before} at the start, {machine_load()} at the end"
    if cached:
        load += (f"; {cached} of the {len(runs)} flights were read from the cache "
                 f"{request.cache_dir} (flown earlier by the same code; the wall time is this "
                 "run's only)")
    result = tradeoff.write(request.out, cfg, points, runs, command, wall, load,
                            reused=len(runs) - len(todo))
    for row in result["points"]:
        echo(f"{row['law']:<12} {row['setting']:<40} outside "
             f"{100 * row['auto_outside_pilot_window_share']:5.1f} %  RMS wy "
             f"{row['rms_omega_y_rad_s']:.3f}  ring {row['time_to_pass_s'] or float('nan'):.1f} s")
    shot = result["moonshot"]
    echo(f"moonshot {'reached' if shot['reached'] else 'not reached'}; wrote "
         f"{request.out}/tradeoff.md, .csv, .json, .png in {wall:.0f} s")
    return 0
