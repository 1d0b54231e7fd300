"""The crossing experiment, small: one participant, one seed, the three modes, in process."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from lab.experiment.crossing import (
    CrossingConfig,
    find_pass,
    run_flight_in_process,
)
from lab.experiment.metrics import run_metrics
from lab.experiment.report import plot_rates, write_rerun, write_tables
from lab.experiment.runner import run_experiment
from schemas.common import Mode
from services.cli import app

SMALL = CrossingConfig(participants=(1,), seeds=1, max_flight_s=12.0,
                       modes=("manual", "assist", "continuous"))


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
    # MANUAL is its own shadow and ignores its IMU: no automatic action, no windows
    assert manual.automatic_action_steps == 0 and manual.windows == 0
    manual_log = logs_by[Mode.MANUAL]
    np.testing.assert_array_equal(manual_log.throttle, manual_log.manual_throttle)
    np.testing.assert_array_equal(manual_log.throttle, manual_log.rest_throttle)
    assert manual.auto_outside_pilot_window_share is None
    # the pilot's own events and the stick detector are the same for every mode until the
    # flights diverge; the shares are measured, not fixed by the mode
    for r in runs:
        assert r.pilot_events > 5 and r.stick_events > 5
        assert 0.0 < r.armed_time_in_pilot_window_share < 1.0
        assert 0.0 < r.armed_time_in_stick_window_share < 1.0
    # CONTINUOUS acts on its IMU at every armed step, so its outside share is about the armed
    # time outside the windows
    cont_log = logs_by[Mode.CONTINUOUS]
    # (all but the arming step itself: entered from neutral motors, the feedback blends in from
    # zero, so that step's command is the sticks' own: the bumpless entry)
    assert cont.automatic_action_steps == int(np.sum(cont_log.armed)) - 1
    assert cont.auto_outside_pilot_window_steps_share == pytest.approx(
        1.0 - cont.armed_time_in_pilot_window_share, abs=0.05)
    # ASSIST is the paper literally (one window per command event, handed back after it): no
    # automatic action outside the reaction window after the pilot's own events, measured from
    # the pilot's event times (and the stick detector) and the motor commands, not the law's
    # window labels
    assert assist.auto_outside_pilot_window_share == 0.0
    assert assist.auto_outside_stick_window_share == 0.0  # nor after the sticks' own changes
    assert assist.windows > 0 and 0.0 < assist.windows_with_stabilising_share <= 1.0
    assert cont.windows == 0 and cont.windows_with_stabilising_share is None
    # the delivered (lagged) stabiliser torque spills out of the STABILISING phase
    assert 0.0 < assist.stabiliser_delivered_outside_stabilising_share < 1.0
    assert cont.stabiliser_delivered_outside_stabilising_share is None
    # the assistance damps the swing the surge excites
    assert assist.rms_omega_y_rad_s < manual.rms_omega_y_rad_s
    assert assist.osc_rms_omega_z_rad_s <= assist.rms_omega_z_rad_s


def test_the_new_laws_fly_and_report_themselves():
    cfg = CrossingConfig(participants=(2,), seeds=1, max_flight_s=8.0,
                         modes=("assist-literal", "assist_turn"), pilot_kinds=("analog",))
    runs, logs = run_experiment(cfg)
    by = {r.mode: r for r in runs}
    assert by["assist-literal"].flight_mode == "assist"
    assert by["assist_turn"].flight_mode == "assist_turn"
    for lg in logs:
        assert lg.self_reported_auto is not None and lg.self_reported_auto.shape == lg.t.shape
    # literal hand-back: the sticks alone between events, so IDLE while a stick is held
    assert by["assist-literal"].armed_time_idle_share > 0.2
    for r in runs:
        assert r.windows > 0 and r.self_reported_auto_outside_pilot_window_share is not None


def test_rest_shadow_is_the_stick_map_alone():
    # with the vehicle truly at rest (no stick, no motion) the at-rest twin and the controller
    # agree; once the vehicle moves, a law that feeds back its IMU differs from its twin
    cfg = CrossingConfig(participants=(1,), seeds=1, max_flight_s=6.0)
    lg = run_flight_in_process(cfg, 1, Mode.CONTINUOUS, 0)
    k = int(np.argmax(lg.armed))
    diff = np.sum(np.abs(lg.throttle - lg.rest_throttle), axis=1)
    assert np.all(diff[:k] == 0.0)  # disarmed: both neutral
    assert np.max(diff[k:]) > 1e-3


def test_in_process_flight_is_deterministic():
    cfg = CrossingConfig(participants=(2,), seeds=1, max_flight_s=4.0)
    for kind in ("discrete", "analog"):
        a = run_flight_in_process(cfg, 2, Mode.ASSIST, 1, kind)
        b = run_flight_in_process(cfg, 2, Mode.ASSIST, 1, kind)
        c = run_flight_in_process(cfg, 2, Mode.ASSIST, 2, kind)
        np.testing.assert_array_equal(a.rate, b.rate)
        np.testing.assert_array_equal(a.throttle, b.throttle)
        np.testing.assert_array_equal(a.pilot_events_t_s, b.pilot_events_t_s)
        assert not np.array_equal(a.rate, c.rate)
        assert a.name == ("" if kind == "discrete" else "analog-") + "p2-assist-1"


def test_pilot_kinds_fly_different_sticks():
    cfg = CrossingConfig(participants=(1,), seeds=1, max_flight_s=5.0)
    discrete = run_flight_in_process(cfg, 1, Mode.ASSIST, 0, "discrete")
    analog = run_flight_in_process(cfg, 1, Mode.ASSIST, 0, "analog")
    armed = discrete.armed
    # the discrete pilot's sticks sit on its 0.1 grid (after the mapper's deadband rescale they
    # take few values); the analog hand's take many
    assert len(np.unique(discrete.sticks[armed, 0])) < 12
    assert len(np.unique(analog.sticks[analog.armed, 0])) > 50
    assert analog.pilot_kind == "analog" and analog.pilot_events_t_s[0] == 0.0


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
    # the pilot let go at its first decision that saw the pass, and says so
    assert lg.passed_t_s < lg.release_t_s < lg.passed_t_s + 0.8
    assert lg.pilot_events_t_s[-1] == pytest.approx(lg.release_t_s)
    assert np.all(lg.sticks[lg.t > lg.release_t_s + 0.01] == 0.0)
    # 1 s after the pass is too short for the release measures (3 s + one swing period)
    assert r.release_pitch_swing_deg is None


def test_report_files(tmp_path, small_runs):
    runs, logs = small_runs
    agg = write_tables(tmp_path, SMALL, runs, "inprocess", "blimp experiment crossing (test)")
    plots = plot_rates(tmp_path, logs)
    rrd = write_rerun(tmp_path / "runs" / f"{logs[1].name}.rrd", logs[1])
    for name in ("metrics.csv", "metrics.json", "metrics.md", "omega_z.png", "omega_y.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert len(plots) == 2 and rrd.stat().st_size > 0
    data = json.loads((tmp_path / "metrics.json").read_text())
    targets = data["aggregate"]["kinds"]["discrete"]["targets"]
    assert len(data["runs"]) == 3 and targets == json.loads(
        json.dumps(agg["kinds"]["discrete"]["targets"]))
    md = (tmp_path / "metrics.md").read_text()
    assert "ASSIST / MANUAL: RMS omega_z (median ratio)" in md
    assert "met" in md or "MISSED" in md
    assert "How every measure is defined, and its limits" in md
    assert len((tmp_path / "metrics.csv").read_text().strip().splitlines()) == 4
    # the runs written are the runs flown: reusable by the trade-off, and refused when the
    # flights would differ
    from lab.experiment.runner import ReuseError, reusable_runs

    known = reusable_runs(SMALL, (tmp_path / "metrics.json",))
    assert repr(known[("discrete", 1, 0, "assist")]) == repr(runs[1])
    with pytest.raises(ReuseError, match="max_flight_s"):
        reusable_runs(SMALL.model_copy(update={"max_flight_s": 11.0}),
                      (tmp_path / "metrics.json",))
    # one row in the per-variant table, one in the per-participant table (one participant)
    assert (tmp_path / "summary.md").read_text().count("| manual |") == 2


@pytest.mark.parametrize("args,needle", [
    (["--transport", "carrier-pigeon"], "--transport"),
    (["--participants", "1,x"], "--participants"),
    (["--participants", "7"], "participant 7"),
    (["--modes", "manual,turbo"], "--modes"),
    (["--modes", "manual,manual"], "twice"),
    (["--pilots", "robot"], "pilot kind"),
    (["--pilots", ""], "--pilots"),
    (["--seeds", "0"], "--seeds"),
    (["--jobs", "0"], "--jobs"),
    (["--manoeuvre-seeds", "0"], "--manoeuvre-seeds"),
    (["--candidate", "continuous", "--modes", "manual,assist"], "--candidate"),
    (["--duration-max", "-1"], "--duration-max"),
    (["--param", "window_s"], "KEY=VALUE"),
    (["--param", "no_such_param=1"], "--param"),
])
def test_cli_bad_arguments_are_one_line(tmp_path, args, needle):
    result = CliRunner().invoke(app, ["experiment", "crossing", "--out", str(tmp_path), *args])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.strip().splitlines() if ln]
    assert len(lines) == 1 and needle in lines[0], result.output


def test_cli_small_run(tmp_path):
    result = CliRunner().invoke(app, [
        "experiment", "crossing", "--out", str(tmp_path), "--seeds", "1", "--participants", "3",
        "--modes", "manual,assist", "--pilots", "discrete,analog", "--duration-max", "3",
        "--rerun", "--no-manoeuvres"])
    assert result.exit_code == 0, result.output
    for name in ("metrics.md", "omega_z.png", "omega_z-analog.png"):
        assert (tmp_path / name).exists(), name
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [
        "analog-p3-assist-0.rrd", "analog-p3-manual-0.rrd", "p3-assist-0.rrd",
        "p3-manual-0.rrd"]
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert "--pilots discrete,analog" in data["command"] and data["load"]


@pytest.mark.parametrize("args,needle", [
    (["pilot", "--input", "synthetic:9", "--lockstep"], "participant must be 1..5"),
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
