"""The crossing experiment with the ASSIST_RATE variant: accepted, measured, reported."""

from __future__ import annotations

import numpy as np
import pytest

from lab.experiment.crossing import FLIGHT_MODES, CrossingConfig
from lab.experiment.metrics import window_end_rate_errors, window_end_rates
from lab.experiment.report import write_tables
from lab.experiment.runner import run_experiment
from schemas.common import Mode


def test_default_variants_are_every_mode_and_the_candidate_is_the_default_mode():
    from lab.experiment.variants import CANDIDATE, VARIANTS
    from services.controller.modes import DEFAULT_FLIGHT_MODE

    assert CrossingConfig().modes == FLIGHT_MODES == (
        "manual", "assist", "assist-literal", "assist_rate", "assist_turn", "continuous")
    assert {VARIANTS[v].mode for v in FLIGHT_MODES} == {
        Mode.MANUAL, Mode.ASSIST, Mode.ASSIST_RATE, Mode.ASSIST_TURN, Mode.CONTINUOUS}
    assert VARIANTS[CANDIDATE].mode is DEFAULT_FLIGHT_MODE
    # the paper's ASSIST under both readings of "handed back"
    # ASSIST is the paper by default; the held-stick reading is the preset's variant.
    assert CrossingConfig().controller_params_obj("assist").window.hand_back == "literal"
    assert CrossingConfig().controller_params_obj("assist-repeat").window.hand_back == "repeat"
    assert CrossingConfig().controller_params_obj("assist-literal").window.hand_back == "literal"
    assert CrossingConfig(modes=(Mode.ASSIST_RATE,)).modes == ("assist_rate",)


def test_window_end_errors_use_the_windows_of_window_end_rates():
    phase = np.array([0, 1, 2, 1, 2, 0, 0, 1, 2, 0])
    count = np.array([0, 1, 1, 2, 2, 2, 2, 3, 3, 3])
    wz = np.array([0.0, 0.1, 0.1, 0.12, 0.11, 0.1, 0.0, 0.0, 0.02, -0.01])
    r_cmd = np.full(10, 0.1)
    ends = window_end_rates(phase, count, wz)
    err = window_end_rate_errors(phase, count, wz, r_cmd)
    assert ends == pytest.approx([0.12, 0.1, 0.01])
    assert err == pytest.approx([0.02, 0.0, 0.11])


def test_report_rows_for_assist_rate(tmp_path):
    cfg = CrossingConfig(participants=(2,), seeds=1, max_flight_s=10.0,
                         modes=(Mode.MANUAL, Mode.ASSIST_RATE, Mode.CONTINUOUS))
    runs, _ = run_experiment(cfg, keep_logs=False)
    by = {r.mode: r for r in runs}
    rate = by["assist_rate"]
    assert rate.windows > 0 and rate.windows_end_near_command_share is not None
    # a torque map commands no rate: near-command and below-threshold are the same measure
    assist_like = by["manual"]
    assert assist_like.windows_end_near_command_share is None  # no windows at all
    assert rate.windows_end_near_command_share != rate.windows_end_below_threshold_share
    assert 0.0 <= rate.auto_outside_pilot_window_share <= 1.0
    assert 0.0 < rate.armed_time_in_pilot_window_share < 1.0
    agg = write_tables(tmp_path, cfg, runs, "inprocess", "test", candidate="assist_rate")
    comps = agg["kinds"]["discrete"]["comparisons"]
    assert comps["assist_rate_vs_manual"]["pairs"] == 1
    text = (tmp_path / "metrics.md").read_text()
    assert "| assist_rate / manual |" in text and "| assist_rate / continuous |" in text
    assert "### Targets (assist_rate)" in text
