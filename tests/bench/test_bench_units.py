"""Pure parts of the bench: number formatting, targets, percentiles, /proc readings, the soak's
maneuver, and the JSON schema file kept in step with the model."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from lab.bench.figures import Figures, format_value
from lab.bench.latency import percentile, summary_ms
from lab.bench.machine import load_average, package_versions, read_proc
from lab.bench.schema import BenchReport, Target, json_schema_text
from lab.bench.session import deviation_stats_ms, soak_script
from services.pilot.script import parse_maneuver

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("value", "text"), [
    (256, "256"), (256.0, "256"), (0, "0"), (0.6185, "0.619"), (22.43, "22.4"),
    (221.3, "221"), (5280.7, "5281"), (float("nan"), "n/a"), (None, "n/a"), (-1.5, "-1.5"),
])
def test_integers_print_as_integers(value, text):
    assert format_value(value) == text


def test_targets_decide_met_and_missed():
    assert Target(op="<=", value=2).met(2.0) and not Target(op="<=", value=2).met(2.01)
    assert Target(op="<", value=5).met(4.99) and not Target(op="<", value=5).met(5.0)
    assert Target(op="==", value=0).met(0) and not Target(op="==", value=0).met(1)
    assert Target(op=">=", value=200).text() == ">= 200"


def test_every_figure_carries_its_load():
    figs = Figures("latency")
    figs.add("a", "a", 3, "", Target(op="==", value=0))
    figs.add("b", "b", float("inf"), "ms", Target(op="<=", value=1))
    a, b = figs.items
    assert a.key == "latency.a" and a.met is False and a.load_1min == figs.load_1min
    assert b.value is None and b.met is None  # not a number: not measured, no verdict


def test_percentiles_and_summaries():
    values = [float(v) for v in range(1, 101)]
    assert percentile(values, 0.5) in (50.0, 51.0)
    assert percentile(values, 0.99) == 99.0
    assert percentile(values, 1.0) == 100.0
    s = summary_ms([1_000_000, 2_000_000, 3_000_000])
    assert s == {"n": 3, "p50_ms": 2.0, "p99_ms": 3.0, "max_ms": 3.0}


def test_period_deviation_of_a_perfect_and_a_late_train():
    period_ns = 10_000_000
    perfect = [k * period_ns for k in range(200)]
    assert deviation_stats_ms(perfect, 0.01, skip=0)["p99_ms"] == pytest.approx(0.0)
    late = perfect[:100] + [t + 4_000_000 for t in perfect[100:]]
    stats = deviation_stats_ms(late, 0.01, skip=0)
    assert stats["max_ms"] == pytest.approx(4.0)
    assert stats["p50_ms"] == pytest.approx(0.0)


def test_proc_reading_of_this_process():
    sample = read_proc(os.getpid())
    assert sample is not None and sample.rss_bytes > 10 * 1024 * 1024 and sample.cpu_s > 0
    assert read_proc(2**22 + 12345) is None  # no such pid
    assert len(load_average()) == 3
    assert package_versions()["pydantic"][0].isdigit()


@pytest.mark.parametrize("seconds", [10.0, 15.0, 65.0, 600.0])
def test_soak_maneuver_parses_and_flies_to_the_end(seconds):
    maneuver = parse_maneuver(soak_script(seconds), "soak")
    text = soak_script(seconds)
    assert text.splitlines()[0].split()[-1] == "arm"
    assert float(text.splitlines()[-1].split()[0]) > seconds  # never ends before the session
    assert maneuver is not None


def test_schema_file_matches_the_model():
    path = REPO / "docs" / "bench" / "bench.schema.json"
    assert path.read_text() == json_schema_text(), (
        "regenerate: python -m lab.bench.schema > docs/bench/bench.schema.json")
    assert json.loads(path.read_text())["title"] == BenchReport.__name__


def test_readme_tables_are_generated_from_the_committed_report():
    from lab.bench.readme import END, START, replace_between_markers, section

    report = BenchReport.model_validate_json((REPO / "docs" / "bench" / "bench.json").read_text())
    readme = (REPO / "README.md").read_text()
    assert replace_between_markers(readme, section(report)) == readme, (
        "regenerate: python -m lab.bench.readme docs/bench/bench.json README.md")
    with pytest.raises(ValueError):
        replace_between_markers("no markers here", "x")
    assert START in readme and END in readme
    assert "| ours / raw echo, p50 (peers as `blimp sim`) |" in section(report)
