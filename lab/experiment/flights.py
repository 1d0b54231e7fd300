"""The experiment's flights: the job lists, flying them (in worker processes), the cache.

`run_experiment` flies every (pilot kind, participant, seed, variant) crossing flight and
`run_manoeuvres` every scripted turn and sweep. In-process flights are sim-time and independent,
so `jobs` > 1 flies them in worker processes (results are the same, in the same order); Zenoh
flights always run one at a time. A per-flight cache (`cache_dir`, keyed by what decides a
flight, one commit of the code only) lets an interrupted run resume; `reusable_runs` reads the
flights of earlier results files.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lab.experiment.crossing import CrossingConfig, FlightLog, run_flight_in_process
from lab.experiment.manoeuvres import (
    TURN_LEVELS,
    SweepResult,
    TurnResult,
    stick_kind_of,
    sweep_flight,
    sweep_summary,
    turn_flight,
    turn_summary,
)
from lab.experiment.metrics import RunMetrics, run_metrics
from lab.pilots.kinds import DEFAULT_PILOT_KIND
from schemas.common import Mode

Progress = Callable[[str], None]


def run_flight(config: CrossingConfig, participant: int, mode: Mode | str, seed: int,
               transport: str = "inprocess", pilot_kind: str = DEFAULT_PILOT_KIND) -> FlightLog:
    """One flight in process (the controller and plant stepped in this interpreter) or over
    Zenoh (the services as processes); the dispatcher lives here, apart from both, so that
    neither flying module imports the other."""
    if transport == "inprocess":
        return run_flight_in_process(config, participant, mode, seed, pilot_kind)
    if transport == "zenoh":
        from lab.experiment.crossing_zenoh import run_flight_zenoh  # processes, Zenoh

        return run_flight_zenoh(config, participant, mode, seed, pilot_kind=pilot_kind)
    raise ValueError(f"transport {transport!r}: use inprocess or zenoh")


@dataclass(frozen=True)
class FlightJob:
    pilot_kind: str
    participant: int
    seed: int
    label: str

    @property
    def name(self) -> str:
        return f"{self.pilot_kind} p{self.participant}-{self.label}-{self.seed}"


def crossing_jobs(config: CrossingConfig) -> list[FlightJob]:
    """Seed by seed, so that an interrupted run (with a cache) holds whole seeds."""
    return [FlightJob(kind, p, seed, label) for seed in range(config.seeds)
            for kind in config.pilot_kinds for p in config.participants
            for label in config.modes]


def flight_key(config: CrossingConfig, job: FlightJob, transport: str) -> str:
    """What decides a flight's result: the flight-defining config, the variant and the job (and
    the code: a cache is only valid for one commit, see `cache_dir`)."""
    import hashlib
    import json

    from lab.experiment.variants import VARIANTS

    cfg = config.model_dump(mode="json")
    v = VARIANTS[job.label]
    text = json.dumps({"config": {k: cfg[k] for k in FLIGHT_DEFINING}, "transport": transport,
                       "mode": v.mode.value, "params": dict(v.params),
                       "job": dataclasses.asdict(job)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _fly_one(config: CrossingConfig, job: FlightJob, transport: str, keep_log: bool,
             cache_dir: Path | None = None) -> tuple[RunMetrics, FlightLog | None]:
    import json
    import pickle

    path = None if cache_dir is None else cache_dir / f"{flight_key(config, job, transport)}.json"
    log_path = None if path is None else path.with_suffix(".log.pickle")
    if path is not None and path.is_file() and (not keep_log or log_path.is_file()):
        row = json.loads(path.read_text())
        log = pickle.loads(log_path.read_bytes()) if keep_log else None
        return RunMetrics(**{k: (float("nan") if v is None and k in _NAN_FIELDS else v)
                             for k, v in row.items()}), log
    log = run_flight(config, job.participant, job.label, job.seed, transport, job.pilot_kind)
    metrics = run_metrics(log, params=config.controller_params_obj(job.label))
    if path is not None:
        from lab.experiment.tables import _json_safe

        path.parent.mkdir(parents=True, exist_ok=True)
        if keep_log:  # the figures' flights: their log too (a cache this process wrote)
            tmp = log_path.with_suffix(".tmp")
            tmp.write_bytes(pickle.dumps(log))
            tmp.replace(log_path)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(_json_safe(metrics.as_dict())))
        tmp.replace(path)
    return metrics, (log if keep_log else None)


def _map(fn: Callable[..., Any], argsets: list[tuple[Any, ...]], jobs: int,
         names: list[str], progress: Progress | None) -> Iterable[Any]:
    """fn(*args) for each, in order; in `jobs` worker processes when jobs > 1."""
    if jobs <= 1:
        for args, name in zip(argsets, names, strict=True):
            result = fn(*args)
            if progress is not None:
                progress(name)
            yield result
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(fn, *args) for args in argsets]
        for future, name in zip(futures, names, strict=True):
            result = future.result()
            if progress is not None:
                progress(name)
            yield result


def run_experiment(config: CrossingConfig, transport: str = "inprocess",
                   progress: Progress | None = None, keep_logs: bool | str = True,
                   jobs: int = 1, cache_dir: Path | None = None
                   ) -> tuple[list[RunMetrics], list[FlightLog]]:
    """Every crossing flight; returns metrics and logs (`keep_logs`: True, False or "seed0",
    the seed-0 logs only, which the figures use). With `cache_dir` each flight's metrics are
    kept there as it lands and a flight already there (and whose log is not needed) is not
    flown again: an interrupted run resumes, and the trade-off reuses the crossing's flights.
    A cache is valid for one commit of the code only (its key does not cover the code)."""
    if transport != "inprocess":
        jobs = 1
    todo = crossing_jobs(config)
    keep = [keep_logs is True or (keep_logs == "seed0" and j.seed == 0) for j in todo]
    runs: list[RunMetrics] = []
    logs: list[FlightLog] = []
    for metrics, log in _map(_fly_one, [(config, j, transport, k, cache_dir) for j, k in zip(
            todo, keep, strict=True)], jobs, [j.name for j in todo], progress):
        runs.append(metrics)
        if log is not None:
            logs.append(log)
    return runs, logs


@dataclass
class ManoeuvreResults:
    turns: list[TurnResult] = field(default_factory=list)
    sweeps: list[SweepResult] = field(default_factory=list)

    def summaries(self) -> tuple[dict[str, Any], dict[str, Any]]:
        return turn_summary(self.turns), sweep_summary(self.sweeps)


def manoeuvre_jobs(config: CrossingConfig, seeds: int,
                   modes: tuple[str, ...] | None = None) -> list[tuple[str, Any]]:
    kinds = list(dict.fromkeys(stick_kind_of(k) for k in config.pilot_kinds))
    out: list[tuple[str, Any]] = []
    for kind in kinds:
        for label in modes or config.modes:
            for seed in range(seeds):
                out += [("turn", (config, label, level, seed, kind)) for level in TURN_LEVELS]
                out.append(("sweep", (config, label, seed, kind)))
    return out


def _manoeuvre(what: str, args: tuple[Any, ...],
               cache_dir: Path | None = None) -> TurnResult | SweepResult:
    import hashlib
    import json

    cls = TurnResult if what == "turn" else SweepResult
    path = None
    if cache_dir is not None:
        cfg = args[0].model_dump(mode="json")
        from lab.experiment.variants import VARIANTS

        v = VARIANTS[args[1]]
        text = json.dumps({"what": what, "config": {k: cfg[k] for k in FLIGHT_DEFINING},
                           "mode": v.mode.value, "params": dict(v.params), "args": args[1:]},
                          sort_keys=True)
        path = cache_dir / f"m-{hashlib.sha256(text.encode()).hexdigest()[:24]}.json"
        if path.is_file():
            return cls(**json.loads(path.read_text()))
    result = turn_flight(*args) if what == "turn" else sweep_flight(*args)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(dataclasses.asdict(result)))
        tmp.replace(path)
    return result


def run_manoeuvres(config: CrossingConfig, seeds: int = 3, progress: Progress | None = None,
                   jobs: int = 1, modes: tuple[str, ...] | None = None,
                   cache_dir: Path | None = None) -> ManoeuvreResults:
    """Turn authority at every level and the sweep, for every variant (`modes`, default the
    config's) and stick kind."""
    todo = manoeuvre_jobs(config, seeds, modes)
    names = [f"{w} {a[1]} " + (f"yaw {a[2]} seed {a[3]} {a[4]}" if w == "turn"
                               else f"seed {a[2]} {a[3]}") for w, a in todo]
    out = ManoeuvreResults()
    for result in _map(_manoeuvre, [(w, a, cache_dir) for w, a in todo], jobs, names,
                       progress):
        (out.turns if isinstance(result, TurnResult) else out.sweeps).append(result)
    return out


class ReuseError(ValueError):
    """A results file given to reuse does not hold the same flights."""


FLIGHT_DEFINING = ("ring_centre_ned_m", "ring_radius_m", "ring_set", "ring_normal_ned",
                   "start_ned_m",
                   "start_yaw_rad", "max_flight_s", "stop_after_pass_s", "imu_rate_hz",
                   "physics_rate_hz", "controller_params")
"""The config fields that, with (pilot kind, participant, seed, variant), decide a flight."""


_NAN_FIELDS = {f.name for f in dataclasses.fields(RunMetrics)
               if f.type == "float"}  # non-optional floats: JSON wrote their NaN as null


def reusable_runs(config: CrossingConfig, paths: tuple[Path, ...]) -> dict[tuple, RunMetrics]:
    """Runs from earlier results with the same flight-defining config, by (kind, participant,
    seed, label). The flights are deterministic, so such a run is the one that would be flown
    (same code assumed: the files come from the same commit). A file that differs is refused."""
    import json

    mine = config.model_dump(mode="json")
    out: dict[tuple, RunMetrics] = {}
    for path in paths:
        data = json.loads(path.read_text())
        theirs = data["config"]
        differs = [k for k in FLIGHT_DEFINING if theirs.get(k) != mine.get(k)]
        if differs:
            raise ReuseError(f"{path}: its flights differ in {', '.join(differs)}")
        for row in data["runs"]:
            run = RunMetrics(**{k: (float("nan") if v is None and k in _NAN_FIELDS else v)
                                for k, v in row.items()})
            out[(run.pilot_kind, run.participant, run.seed, run.mode)] = run
    return out
