"""The crossing experiment, small: one participant, one seed, the three modes, in process."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from schemas.common import Mode
from services.cli import app
from services.experiment.crossing import (
    CrossingConfig,
    find_pass,
    run_flight_in_process,
)
from services.experiment.metrics import run_metrics
from services.experiment.report import plot_rates, run_experiment, write_rerun, write_tables

SMALL = CrossingConfig(participants=(1,), seeds=1, max_flight_s=12.0)


@pytest.fixture(scope="module")
def small_runs():
    return run_experiment(SMALL)


def test_every_mode_flies_the_same_pilot(small_runs):
    runs, logs = small_runs
    assert [r.mode for r in runs] == ["manual", "assist", "continuous"]
    for lg in logs:
        assert len(lg) == 1201 and lg.t[-1] == pytest.approx(12.0)
        assert lg.armed[-1], lg.name  # the synthetic pilot arms; no mode request needed
        assert np.max(np.abs(lg.position[-1] - lg.position[0])) > 0.3  # it went somewhere
    # before arming the sticks and the plant are identical in every mode
    first = logs[0]
    k = int(np.argmax(first.armed))
    for lg in logs[1:]:
        np.testing.assert_array_equal(lg.position[:k + 1], first.position[:k + 1])


def test_mode_signatures(small_runs):
    runs, logs = small_runs
    by = {r.mode: r for r in runs}
    logs_by = {lg.mode: lg for lg in logs}
    manual, assist, cont = by["manual"], by["assist"], by["continuous"]
    # MANUAL is its own shadow: no automatic action, no windows, no stabiliser
    assert manual.automatic_action_steps == 0 and manual.windows == 0
    manual_log = logs_by[Mode.MANUAL]
    np.testing.assert_array_equal(manual_log.throttle, manual_log.manual_throttle)
    # By the controller's own phase labels ASSIST acts only in windows and CONTINUOUS only
    # outside (true by construction, kept for reference) ...
    assert assist.windows > 0
    assert assist.stabiliser_commanded_outside_stabilising_share == 0.0
    assert assist.automatic_action_steps > 0
    assert assist.automatic_action_outside_phase_label_share == 0.0
    assert cont.automatic_action_outside_phase_label_share == pytest.approx(1.0)
    # ... the mode-independent human windows are the same for every mode (same sticks until
    # the flights diverge) and the shares are measured, not fixed by the mode
    for r in runs:
        assert 0.0 < r.armed_time_in_human_window_share < 1.0 and r.human_events > 0
    assert manual.automatic_action_outside_human_window_share is None
    # CONTINUOUS acts at every armed step, so its outside share is the armed time outside
    # the human windows; ASSIST's back-to-back windows under a held stick act outside them too
    assert cont.automatic_action_steps == cont.samples - int(np.argmax(logs_by[Mode.CONTINUOUS]
                                                                      .armed))
    assert cont.automatic_action_outside_human_window_share == pytest.approx(
        1.0 - cont.armed_time_in_human_window_share, abs=0.01)
    assert 0.0 < assist.automatic_action_outside_human_window_share < 1.0
    # the delivered (lagged) stabiliser torque spills out of the STABILISING phase
    assert 0.0 < assist.stabiliser_delivered_outside_stabilising_share < 1.0
    assert cont.stabiliser_delivered_outside_stabilising_share is None
    # the assistance damps the swing the surge excites
    assert assist.rms_omega_y_rad_s < manual.rms_omega_y_rad_s


def test_in_process_flight_is_deterministic():
    cfg = CrossingConfig(participants=(2,), seeds=1, max_flight_s=4.0)
    a = run_flight_in_process(cfg, 2, Mode.ASSIST, 1)
    b = run_flight_in_process(cfg, 2, Mode.ASSIST, 1)
    c = run_flight_in_process(cfg, 2, Mode.ASSIST, 2)
    np.testing.assert_array_equal(a.rate, b.rate)
    np.testing.assert_array_equal(a.throttle, b.throttle)
    assert not np.array_equal(a.rate, c.rate)


def test_flight_stops_after_the_ring_pass():
    # a near ring straight ahead: every participant gets through it quickly
    cfg = CrossingConfig(ring_centre_ned_m=(1.2, 0.0, -1.5), ring_normal_ned=(1.0, 0.0, 0.0),
                         ring_radius_m=0.5, max_flight_s=30.0, stop_after_pass_s=1.0)
    lg = run_flight_in_process(cfg, 1, Mode.ASSIST, 0)
    assert lg.passed_t_s is not None, "did not pass a ring 1.2 m ahead in 30 s"
    assert lg.t[-1] == pytest.approx(lg.passed_t_s + 1.0, abs=0.011)
    assert find_pass(lg.ring, lg.t, lg.position) is not None
    r = run_metrics(lg)
    assert r.passed and 0 < r.time_to_pass_s < 30


def test_report_files(tmp_path, small_runs):
    runs, logs = small_runs
    agg = write_tables(tmp_path, SMALL, runs, "inprocess", "blimp experiment crossing (test)")
    plots = plot_rates(tmp_path, logs)
    rrd = write_rerun(tmp_path / "runs" / f"{logs[1].name}.rrd", logs[1])
    for name in ("metrics.csv", "metrics.json", "metrics.md", "omega_z.png", "omega_y.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert len(plots) == 2 and rrd.stat().st_size > 0
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert len(data["runs"]) == 3 and data["aggregate"]["targets"] == json.loads(
        json.dumps(agg["targets"]))
    md = (tmp_path / "metrics.md").read_text()
    assert "median RMS omega_z ratio ASSIST/MANUAL" in md and ("PASS" in md or "MISS" in md)
    assert len((tmp_path / "metrics.csv").read_text().strip().splitlines()) == 4


@pytest.mark.parametrize("args,needle", [
    (["--transport", "carrier-pigeon"], "--transport"),
    (["--participants", "1,x"], "--participants"),
    (["--participants", "7"], "participant 7"),
    (["--modes", "manual,turbo"], "--modes"),
    (["--seeds", "0"], "--seeds"),
    (["--duration-max", "-1"], "--duration-max"),
])
def test_cli_bad_arguments_are_one_line(tmp_path, args, needle):
    result = CliRunner().invoke(app, ["experiment", "crossing", "--out", str(tmp_path), *args])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.strip().splitlines() if ln]
    assert len(lines) == 1 and needle in lines[0], result.output


def test_cli_small_run(tmp_path):
    result = CliRunner().invoke(app, [
        "experiment", "crossing", "--out", str(tmp_path), "--seeds", "1", "--participants", "3",
        "--modes", "manual,assist", "--duration-max", "3", "--rerun"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "metrics.md").exists() and (tmp_path / "omega_z.png").exists()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [
        "p3-assist-0.rrd", "p3-manual-0.rrd"]


@pytest.mark.parametrize("args,needle", [
    (["pilot", "--input", "synthetic:9", "--lockstep"], "participant must be 1..3"),
    (["sim", "--lockstep", "--pilot", "synthetic:1", "--pilot-set", "novalue"], "KEY=VALUE"),
])
def test_synthetic_pilot_cli_errors_are_one_line(args, needle):
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.strip().splitlines() if ln]
    assert len(lines) == 1 and needle in lines[0], result.output


def test_synthetic_source_uses_the_config_ring_and_seed():
    from services.pilot.service import PilotConfig, make_source

    cfg = CrossingConfig().pilot_config(2, 1)
    source = make_source(cfg)
    assert source.pilot.ring == CrossingConfig().ring()
    assert source.pilot.traits.name.startswith("p2")
    default = make_source(PilotConfig(input="synthetic"))
    assert default.pilot.traits.name.startswith("p1")
