"""The frontier's summary and physical limits (lab/experiment/frontier.py) on made-up flights."""

from __future__ import annotations

import json
import math

import pytest

from lab.experiment.frontier import load_runs, physical_limits, summarise, write
from services.common.vehicle import VehicleParams


def run(mode: str, participant: int, seed: int, **values) -> dict:
    base = {"mode": mode, "participant": participant, "seed": seed, "pilot_kind": "analog",
            "passed": True, "time_to_pass_s": 20.0, "rms_omega_y_rad_s": 0.05,
            "release_pitch_swing_deg": 0.05, "opposing_torque_share": 0.0,
            "idle_while_steady_share": 0.5}
    return {**base, **values}


def test_ratios_are_to_manuals_time_and_continuous_swing():
    runs = [run("manual", 1, 0, time_to_pass_s=30.0, release_pitch_swing_deg=1.0),
            run("continuous", 1, 0, release_pitch_swing_deg=0.04),
            run("assist_turn", 1, 0, time_to_pass_s=24.0, release_pitch_swing_deg=0.02),
            run("assist_turn", 2, 0, time_to_pass_s=36.0, passed=False)]
    rows = {r["label"]: r for r in summarise(runs)}
    turn = rows["assist_turn"]
    assert (turn["flights"], turn["passed"]) == (2, 1)
    assert turn["time_ratio_manual"] == pytest.approx(24.0 / 30.0)  # passed flights only
    assert turn["swing_ratio_continuous"] == pytest.approx(0.035 / 0.04)


def test_a_flight_in_two_files_counts_once_and_other_kinds_are_left_out(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"runs": [run("manual", 1, 0), run("manual", 1, 1)]}))
    b.write_text(json.dumps({"runs": [run("manual", 1, 0, time_to_pass_s=99.0),
                                      run("manual", 2, 0, pilot_kind="discrete")]}))
    runs = load_runs([a, b], "analog")
    assert len(runs) == 2 and all(r["time_to_pass_s"] == 20.0 for r in runs)


def test_the_limits_come_from_the_vehicle():
    v = VehicleParams()
    lim = physical_limits(v)
    drag = v.rotational_drag_n_m_s[2] + v.linear_drag_n_s_m[0] * v.r3_m ** 2
    assert lim["yaw_drag_time_constant_s"] == pytest.approx(v.inertia_cg_kg_m2[2] / drag)
    # the drag slows an overshoot an order of magnitude slower than the reverse couple
    assert lim["drag_stop_overshoot_s"] > 5.0 * lim["couple_stop_overshoot_s"]
    assert lim["swing_period_s"] == pytest.approx(1.43, abs=0.01)
    assert math.isfinite(lim["swing_decay_time_constant_s"]) and lim["coast_time_constant_s"] > 0


def test_write_makes_the_figure_and_the_table(tmp_path):
    src = tmp_path / "metrics.json"
    src.write_text(json.dumps({"runs": [run("manual", 1, 0, time_to_pass_s=30.0),
                                        run("continuous", 1, 0), run("assist_turn", 1, 0)]}))
    write(tmp_path / "out", [src], "analog", "python -m lab.experiment.frontier")
    assert (tmp_path / "out" / "frontier.png").stat().st_size > 0
    assert "| assist_turn | 1/1 |" in (tmp_path / "out" / "frontier.md").read_text()
