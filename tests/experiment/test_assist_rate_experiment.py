"""The crossing experiment with the ASSIST_RATE variant: accepted, measured, reported."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.common import Mode
from services.experiment.crossing import FLIGHT_MODES, CrossingConfig
from services.experiment.metrics import window_end_rate_errors, window_end_rates
from services.experiment.report import run_experiment, write_tables


def test_default_modes_are_unchanged_and_assist_rate_is_accepted():
    assert CrossingConfig().modes == FLIGHT_MODES == (Mode.MANUAL, Mode.ASSIST, Mode.CONTINUOUS)
    assert CrossingConfig(modes=(Mode.ASSIST_RATE,)).modes == (Mode.ASSIST_RATE,)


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
    assert by["manual"].windows_end_near_command_share is None
    # by the controller's own labels (true by construction) ...
    assert rate.automatic_action_outside_phase_label_share in (0.0, None)
    assert rate.stabiliser_commanded_outside_stabilising_share in (0.0, None)
    # ... and the measures that can fail are reported, as shares
    assert 0.0 <= rate.automatic_action_outside_human_window_share <= 1.0
    assert 0.0 < rate.armed_time_in_human_window_share < 1.0
    agg = write_tables(tmp_path, cfg, runs, "inprocess", "test")
    assert agg["assist_rate_vs_manual"]["pairs"] == 1
    text = (tmp_path / "metrics.md").read_text()
    assert "| ASSIST_RATE / MANUAL |" in text and "| ASSIST_RATE / CONTINUOUS |" in text
    assert "Targets (ASSIST_RATE vs MANUAL" in text
