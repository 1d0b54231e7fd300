"""`blimp bench` as a user runs it: the quick run keeps the command working end to end.

Nothing here asserts a time: the figures and their met/missed marks are the bench's business.
What is checked is that every group ran, the table prints, and the JSON is a valid report.
"""

from __future__ import annotations

import json
import re

import pytest

from lab.bench.schema import GROUPS, BenchReport
from tests.helpers.procs import run_blimp


@pytest.mark.zenoh
@pytest.mark.slow
@pytest.mark.timeout(450)  # whichever test comes first pays for the one run
def test_bench_all_quick_runs_every_group(quick_bench):
    result, out = quick_bench
    # The groups' own errors first: CI shows only the head and tail of a long message.
    errors = [line.strip() for line in result.stdout.splitlines()
              if line.strip().startswith("error:")]
    assert result.returncode == 0, "\n".join(errors) + "\n" + result.stdout + result.stderr
    report = BenchReport.model_validate_json(out.read_text())
    assert [g.group for g in report.groups] == list(GROUPS)
    for group in report.groups:
        assert group.error is None, group.error
        assert group.figures, group.group
    figures = report.figures()
    # The figures the issue asks for, each present under a stable key.
    for key in ("latency.peers.ratio_p50", "latency.router.ratio_p50",
                "latency.peers.raw_one_way_p50_ms", "loop.step_assist_p50_us",
                "loop.control_200hz_dev_p99_ms", "loop.cpu_100hz_controller",
                "sim.one_blimp_rtf", "sim.batch256_rtf", "sim.lockstep_rtf",
                "telemetry.v8_dropped", "telemetry.v1_imu_lag_p50_ms",
                "soak.telemetry_rss_growth_mb", "soak.rejected",
                "rt.units.control_200hz_dev_p99_ms", "rt.default.ratio_100hz_p50"):
        assert key in figures, key
    assert all(f.met is not None for f in figures.values()
               if f.target is not None and f.value is not None)
    assert report.machine.cores >= 1 and report.machine.packages["eclipse-zenoh"]
    assert report.quick
    # The table: counts as integers, targets with a verdict.
    assert re.search(r"pilot events timed \(peers\)\s+\d+\n", result.stdout)  # an int
    # No padded float ("256.000"); three significant figures may well read 0.000191.
    assert not re.search(r"\.000(?!\d)", result.stdout), result.stdout
    assert re.search(r"<= 2x\s+(met|MISSED)", result.stdout)
    assert json.loads(out.read_text())["schema_version"] == 1


@pytest.mark.parametrize("args", [["bogus"], ["soak", "--minutes", "0"],
                                  ["--json", "/proc/no/such/dir/x.json"]])
def test_bench_bad_arguments_are_one_line_errors(args):
    result = run_blimp("bench", *args, timeout_s=30)
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert "machine:" not in result.stdout  # refused before anything ran


@pytest.mark.parametrize(("group", "refused"), [("all", True), ("telemetry", True),
                                                ("loop", True), ("latency", False)])
def test_groups_that_need_rerun_name_the_extra_before_anything_runs(monkeypatch, group, refused):
    """A `[vehicle]`-only install has no Rerun: the groups that need it are refused in one line
    naming the extra (the CLI prints it as `error: ...`), before the machine line is printed."""
    import importlib.util

    from lab.bench import runner
    from services.common.extras import MissingExtraError

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: (
        None if name.split(".")[0] == "rerun" else real_find_spec(name, *a)))
    class Ran(Exception):
        """The (stubbed) run was reached."""

    def run_bench(*args, **kwargs):
        raise Ran

    monkeypatch.setattr(runner, "run_bench", run_bench)
    printed: list[str] = []
    if refused:
        with pytest.raises(MissingExtraError, match=rf"^blimp bench {group} needs the 'ground' "
                                                     r"extra \(rerun-sdk is not installed\)"):
            runner.main(group, True, None, None, echo=printed.append)
        assert printed == []
    else:
        with pytest.raises(Ran):
            runner.main(group, True, None, None, echo=printed.append)
