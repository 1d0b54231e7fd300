"""`blimp bench`: runs the groups, turns their raw numbers into figures with targets, prints the
table and writes the JSON report (schema: lab.bench.schema.BenchReport).

Targets and where they come from:
- latency: ours / raw zenoh echo <= 2 (issue 14), p99 <= 20 ms (a tenth of the 200 ms human
  reaction window the assistance lives in), no event without its motor command.
- loop: controller step median <= 50 us (a 200 Hz loop keeps >99 % of its period free); p99
  deviation of the loop period < half a period (no sample late enough to merge with the next).
- sim: one blimp >= 200x real time, a batch of 256 >= 5000x aggregate (the quiet-machine figures
  the project promised); lockstep over Zenoh faster than real time (> 1x).
- telemetry: 0 dropped at the offered rate.
- soak: RSS growth < 5 MB per service over the session, 0 rejections, 0 drops.
"""

from __future__ import annotations

import contextlib
import math
import os
import platform
import shlex
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from lab.bench.figures import Figures, format_group
from lab.bench.groups import (
    group_latency,
    group_loop,
    group_mavlink,
    group_sim,
    group_soak,
    group_telemetry,
)
from lab.bench.machine import cpu_model, load_average, package_versions, python_version
from lab.bench.schema import GROUPS, BenchReport, Group, GroupResult, Machine
from services.common.extras import require


class BenchArgumentError(ValueError):
    """A bad group, duration or path: one line for the CLI, raised before anything runs."""


NEEDS_MODULE: dict[Group, str] = {"loop": "rerun", "telemetry": "rerun", "soak": "rerun",
                                  "mavlink": "pymavlink"}
"""What a group needs beyond the core install: `telemetry` logs to Rerun in this process, `loop`
and `soak` watch a `blimp sim` whose telemetry child does (the 'ground' extra)."""



def _git_commit() -> str | None:
    with contextlib.suppress(Exception):
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5, cwd=Path(__file__).resolve().parents[2])
        if out.returncode == 0:
            return out.stdout.strip()
    return None


def run_bench(groups: Sequence[Group], quick: bool = False, minutes: float | None = None,
              on_group: Callable[[GroupResult], None] | None = None) -> BenchReport:
    started = datetime.now(UTC).isoformat(timespec="seconds")
    load_start = load_average()
    soak_minutes = minutes if minutes is not None else (0.1 if quick else 10.0)
    results = []
    context: dict[str, Any] = {}  # figures one group hands to a later one (same run)
    for group in groups:
        figs, details, notes = Figures(group), {}, []
        t0, l0 = time.monotonic(), load_average()
        error = None
        try:
            if group == "soak":
                group_soak(quick, figs, details, notes, soak_minutes)
            else:
                {"latency": group_latency, "loop": group_loop, "sim": group_sim,
                 "telemetry": group_telemetry, "mavlink": group_mavlink}[group](
                    quick, figs, details, notes, context)
        except Exception as exc:  # noqa: BLE001 - one failed group is reported, the rest run
            error = f"{type(exc).__name__}: {exc}"
        result = GroupResult(group=group, wall_s=time.monotonic() - t0, load_start=l0,
                             load_end=load_average(), figures=figs.items,
                             details=_jsonable(details), notes=notes, error=error)
        results.append(result)
        if on_group is not None:
            on_group(result)
    machine = Machine(cores=os.cpu_count() or 1, cpu_model=cpu_model(),
                      memory_bytes=os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"),
                      platform=platform.platform(), python=python_version(),
                      packages=package_versions(), load_start=load_start,
                      load_end=load_average())
    return BenchReport(command=shlex.join(["blimp", *sys.argv[1:]]) if sys.argv else "blimp bench",
                       git_commit=_git_commit(), started_utc=started,
                       finished_utc=datetime.now(UTC).isoformat(timespec="seconds"),
                       quick=quick, machine=machine, groups=results)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def main(group: str, quick: bool, json_path: Path | None, minutes: float | None,
         echo: Callable[[str], None] = print) -> int:
    """The `blimp bench` command; returns the exit status (1 if any group failed to run)."""
    if group != "all" and group not in GROUPS:
        raise BenchArgumentError(f"bench group {group!r}: use one of {', '.join(GROUPS)} or all")
    if minutes is not None and not (0 < minutes <= 24 * 60):
        raise BenchArgumentError(f"--minutes {minutes:g}: must be > 0 and at most 1440")
    if json_path is not None:
        if json_path.is_dir():
            raise BenchArgumentError(f"--json {json_path}: is a directory")
        try:  # fail now, not after a 15-minute run
            json_path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BenchArgumentError(f"--json {json_path}: {exc.strerror or exc}") from exc
    selected: list[Group] = list(GROUPS) if group == "all" else [group]  # type: ignore[list-item]
    for needed in sorted({NEEDS_MODULE[g] for g in selected if g in NEEDS_MODULE}):
        require(needed, f"bench {group}")  # one line naming the extra, before anything runs
    load = load_average()
    echo(f"machine: {os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} "
         f"{load[2]:.2f} at start")
    report = run_bench(selected, quick=quick, minutes=minutes,
                       on_group=lambda r: echo(format_group(r)))
    end = report.machine.load_end
    echo(f"load average at end: {end[0]:.2f} {end[1]:.2f} {end[2]:.2f}")
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(report.model_dump_json(indent=2) + "\n")
        echo(f"wrote {json_path}")
    return 1 if any(g.error for g in report.groups) else 0
