"""`blimp bench rt`: the units it reads, the reference parsers, and the command's report shape.

No time is asserted: the run is short (1 s per condition and rate, no hogs) and checks that every
figure is there and is a real measurement (samples counted, numbers consistent with the details
they come from), never what the numbers are.
"""

from __future__ import annotations

import math
import os

import pytest

from lab.bench.rt import CONDITIONS, RATES_HZ, parse_cyclictest
from lab.bench.schema import BenchReport
from lab.bench.units import (
    INSTALLED_BLIMP,
    bench_argv,
    parse_service,
    read_onboard_units,
)
from tests.helpers.procs import run_blimp

EXEC = ("/opt/blimp/venv/bin/blimp controller --vehicle-id ${BLIMP_VEHICLE_ID} "
        "--zenoh-config /etc/blimp/a.json5 --realtime gc,mlock")
UNIT = f"""
[Unit]
Description=x
CPUSchedulingPolicy=rr

[Service]
ExecStart={EXEC}
# a comment
CPUSchedulingPolicy=fifo
CPUSchedulingPriority=30
CPUAffinity=0-1 3
LimitMEMLOCK=infinity
AmbientCapabilities=CAP_SYS_NICE
AmbientCapabilities=CAP_IPC_LOCK
User=blimp
"""


def test_a_unit_is_read_as_systemd_reads_it():
    unit = parse_service(UNIT)
    assert unit.policy == "fifo" and unit.priority == 30  # [Unit]'s line is not the service's
    assert unit.cpus == (0, 1, 3) and unit.memlock_unlimited and unit.user == "blimp"
    assert unit.capabilities == ("CAP_SYS_NICE", "CAP_IPC_LOCK")  # repeated lines add up
    assert parse_service(UNIT + "AmbientCapabilities=\n").capabilities == ()  # empty resets
    assert unit.exec_start[0] == INSTALLED_BLIMP
    with pytest.raises(ValueError, match="ExecStart"):
        parse_service("[Service]\nUser=blimp\n")


def test_the_units_command_line_runs_here_with_or_without_its_realtime():
    unit = parse_service(UNIT)
    blimp = ["python", "-m", "services.cli"]
    replace = {"${BLIMP_VEHICLE_ID}": "v1", "/etc/blimp/a.json5": "/run/x/a.json5"}
    argv = bench_argv(unit, blimp, replace, ("--imu-rate", "200"))
    assert argv == [*blimp, "controller", "--vehicle-id", "v1", "--zenoh-config",
                    "/run/x/a.json5", "--realtime", "gc,mlock", "--imu-rate", "200"]
    plain = bench_argv(unit, blimp, replace, drop_realtime=True)
    assert plain[-2:] == ["--realtime", "off"] and plain.count("--realtime") == 1
    assert "gc,mlock" not in plain


def test_the_shipped_onboard_units_carry_the_real_time_settings():
    units = read_onboard_units()
    assert set(units) == {"router", "driver", "controller"}
    for name, unit in units.items():
        assert unit.policy == "fifo" and unit.priority is not None and 1 <= unit.priority <= 99
        assert unit.memlock_unlimited and unit.user == "blimp", name
        assert set(unit.capabilities) == {"CAP_SYS_NICE", "CAP_IPC_LOCK"}, name
        words = list(unit.exec_start)
        assert words[words.index("--realtime") + 1] == "gc,mlock", name
    # The driver samples the IMU: it is never behind the services it feeds.
    assert units["driver"].priority >= units["controller"].priority


CYCLICTEST = """# /dev/cpu_dma_latency set to 0us
000000 000000
000010 000050
000011 000040
000020 000009
000100 000001
# Total: 000000100
# Min Latencies: 00010
# Avg Latencies: 00012
# Max Latencies: 00100
# Histogram Overflows: 00000
"""


def test_cyclictest_histogram_quantiles():
    got = parse_cyclictest(CYCLICTEST)
    assert got["n"] == 100
    assert got["p50_ms"] == 0.010 and got["p99_ms"] == 0.020 and got["max_ms"] == 0.100
    with pytest.raises(RuntimeError):
        parse_cyclictest("# nothing\n")


@pytest.mark.zenoh
@pytest.mark.slow
@pytest.mark.timeout(450)  # whichever test comes first pays for the one run
def test_bench_rt_reports_every_figure_from_real_runs(quick_bench):
    result, out = quick_bench
    assert result.returncode == 0, result.stdout + result.stderr
    report = BenchReport.model_validate_json(out.read_text())
    (group,) = [g for g in report.groups if g.group == "rt"]
    assert group.error is None, group.error
    figures = report.figures()
    details = group.details
    assert details["hogs"] == 0 and figures["rt.hogs"].value == 0
    units = read_onboard_units()
    for rate in RATES_HZ:
        for condition in CONDITIONS:
            run = details["runs"][f"{condition}_{rate}hz"]
            assert run["rate_hz"] == rate
            # Real measurements: samples were timed, intervals average near the period.
            for series in ("control_deviation", "imu_deviation"):
                assert run[series]["n"] >= 0.5 * rate, (condition, rate, series, run[series])
                assert abs(run[series]["mean_interval_ms"] - 1e3 / rate) < 0.5 * 1e3 / rate
            lat = run["latency"]
            # Every pilot event timed or counted lost (a loaded machine may lose one in 200 ms).
            assert lat["ours"]["n"] + lat["lost"]["ours"] == 4 and lat["ours"]["n"] >= 1
            assert lat["raw_echo"]["n"] + lat["lost"]["raw"] >= 4 and lat["raw_echo"]["n"] >= 1
            assert set(run["cpu_share_of_one_core"]) == {"router", "driver", "controller",
                                                         "echo"}
            key = f"rt.{condition}"
            for stat in ("p50", "p99", "max"):
                value = figures[f"{key}.control_{rate}hz_dev_{stat}_ms"].value
                assert value == pytest.approx(run["control_deviation"][f"{stat}_ms"])
                assert figures[f"{key}.imu_{rate}hz_dev_{stat}_ms"].value is not None
            ratio = figures[f"{key}.ratio_{rate}hz_p50"].value
            assert ratio == pytest.approx(lat["ours"]["p50_ms"] / lat["raw_echo"]["p50_ms"])
            assert math.isfinite(ratio) and ratio > 0
            for service in ("router", "driver", "controller"):
                assert figures[f"{key}.cpu_{rate}hz_{service}"].value > 0
            bare = figures[f"{key}.bare_loop_{rate}hz_p99_ms"].value
            assert bare is not None and bare >= 0
            # Judged only with the settings; the other condition is the comparison.
            judged = figures[f"{key}.control_{rate}hz_dev_p99_ms"].target is not None
            assert judged == (condition == "units")
            applied = run["applied"]
            if condition == "default":
                assert {a["policy"] for a in applied.values()} == {"other"}
                assert all(not c for c in run["realtime_counters"].values())
            elif os.geteuid() == 0:  # root may take SCHED_FIFO: the units' priorities stand
                for name in ("router", "driver", "controller"):
                    assert applied[name]["policy"] == "fifo"
                    assert applied[name]["priority"] == units[name].priority
                    assert run["realtime_counters"][name]["rt.fifo_priority"] == \
                        units[name].priority
    assert "rt" in result.stdout and "with the units' settings" in result.stdout


@pytest.mark.parametrize("args", [["rt", "--hogs", "-1"], ["rt", "--hogs", "65"],
                                  ["rt", "--seconds", "0"]])
def test_bench_rt_bad_arguments_are_one_line_errors(args):
    result = run_blimp("bench", *args, timeout_s=30)
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert "machine:" not in result.stdout


def test_readme_rt_table_is_generated_from_the_committed_report():
    from lab.bench.readme import RT_END, RT_START, replace_between_markers, rt_section
    from tests.helpers.procs import REPO

    report = BenchReport.model_validate_json((REPO / "docs" / "bench" / "rt.json").read_text())
    assert [g.group for g in report.groups] == ["rt"] and report.groups[0].error is None
    readme = (REPO / "README.md").read_text()
    body = rt_section(report, "docs/bench/rt.json")
    assert replace_between_markers(readme, body, RT_START, RT_END) == readme, (
        "regenerate: python -m lab.bench.readme docs/bench/rt.json README.md")
