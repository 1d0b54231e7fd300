"""Scripted manoeuvres (turn authority, stick sweep), the runner's workers, the trade-off."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lab.experiment.crossing import CrossingConfig
from lab.experiment.manoeuvres import (
    ScriptedSticks,
    sweep_flight,
    sweep_targets,
    turn_flight,
    turn_summary,
    turn_targets,
)
from lab.experiment.runner import run_experiment
from lab.experiment.tradeoff import MOONSHOT_OUTSIDE, moonshot, summarise

CFG = CrossingConfig()


def test_turn_script():
    assert turn_targets(0.6, 0.5) == (0.0, 0.0, 0.0, 0.0)  # arming
    assert turn_targets(0.6, 2.0) == (0.4, 0.0, 0.0, 0.0)
    assert turn_targets(0.6, 5.0) == (0.4, 0.0, 0.0, 0.6)
    assert turn_targets(0.6, 8.0) == (0.0, 0.0, 0.0, 0.0)  # released
    assert max(abs(sweep_targets(t)[3]) for t in np.arange(4, 16, 0.01)) == pytest.approx(
        0.6, abs=1e-3)
    sticks = ScriptedSticks(lambda t: turn_targets(1.0, t), "analog", 0)
    samples = [sticks(t, None) for t in np.round(np.arange(0, 6, 0.01), 9)]
    assert samples[0].arm and not samples[150].arm
    yaw = [s.yaw_norm for s in samples[450:]]
    assert 0.9 < np.mean(yaw) <= 1.0 and len(set(yaw)) > 10  # a hand at full stick, clipped


@pytest.fixture(scope="module")
def turns():
    return [turn_flight(CFG, label, level, 0, "discrete")
            for label in ("manual", "continuous") for level in (0.3, 1.0)]


def test_turn_authority_measures(turns):
    by = {(r.mode, r.level): r for r in turns}
    # CONTINUOUS reads full stick as its 0.5 rad/s setpoint and holds it
    assert by[("continuous", 1.0)].steady_rate_rad_s == pytest.approx(0.5, abs=0.05)
    assert by[("continuous", 0.3)].steady_rate_rad_s == pytest.approx(0.15, abs=0.03)
    # the heading change over the 4 s hold is the integral of the rate (less than 4 s of it)
    r = by[("continuous", 1.0)]
    assert 0.5 * r.steady_rate_rad_s * 4.0 < np.radians(r.heading_change_deg) < \
        r.steady_rate_rad_s * 4.0
    # MANUAL spins up far faster, and keeps spinning after the release; CONTINUOUS stops
    assert by[("manual", 0.3)].heading_change_deg > by[("continuous", 0.3)].heading_change_deg
    assert by[("manual", 1.0)].release_max_omega_z_rad_s > 0.3
    assert by[("continuous", 1.0)].release_max_omega_z_rad_s < 0.02
    assert r.hold_windows == 0 and r.hold_windows_with_stabilising_share is None
    s = turn_summary(turns)
    assert s["continuous"]["discrete"]["1.0"]["seeds"] == 1
    assert s["manual"]["discrete"]["0.3"]["median_steady_rate_rad_s"] == pytest.approx(
        by[("manual", 0.3)].steady_rate_rad_s)


def test_stick_sweep_measures():
    r = sweep_flight(CFG, "assist", 0, "analog")
    assert r.windows_per_s > 1.0 and 0.0 <= r.windows_with_stabilising_share <= 1.0
    assert 0.0 <= r.omega_z_lag_s <= 1.5 and r.peak_omega_z_rad_s > r.rms_omega_z_rad_s > 0.0
    assert 0.0 <= r.auto_outside_stick_window_share <= 1.0


def test_workers_and_the_cache_give_the_same_results_in_the_same_order(tmp_path):
    cfg = CrossingConfig(participants=(1, 2), seeds=1, max_flight_s=4.0, modes=("assist",),
                         pilot_kinds=("analog",))
    seq, _ = run_experiment(cfg, keep_logs=False, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.json"))) == 2
    cached, _ = run_experiment(cfg, keep_logs=False, cache_dir=tmp_path)
    assert [repr(r) for r in seq] == [repr(r) for r in cached]
    other = cfg.model_copy(update={"max_flight_s": 3.0})  # another flight: not the cached one
    assert run_experiment(other, keep_logs=False, cache_dir=tmp_path)[0][0].samples == 301
    par, logs = run_experiment(cfg, keep_logs="seed0", jobs=2)
    assert [repr(r) for r in seq] == [repr(r) for r in par]  # repr: NaN equals NaN
    assert [lg.name for lg in logs] == ["analog-p1-assist-0", "analog-p2-assist-0"]


def _run(label: str, outside: float | None, wy: float, passed: bool = True):
    return SimpleNamespace(mode=label, passed=passed, auto_outside_pilot_window_share=outside,
                           auto_outside_pilot_window_steps_share=outside,
                           rms_omega_y_rad_s=wy, whole_rms_omega_y_rad_s=wy,
                           rms_omega_z_rad_s=0.1, time_to_pass_s=20.0,
                           release_pitch_swing_deg=0.1)


def test_tradeoff_frontier_and_moonshot():
    pts = [SimpleNamespace(label=x, law=x.upper(), setting="-")
           for x in ("manual", "continuous", "a", "b", "c")]
    runs = [_run("manual", None, 0.4), _run("continuous", 0.4, 0.05), _run("a", 0.3, 0.06),
            _run("b", 0.04, 0.08), _run("c", 0.35, 0.07)]
    rows = {r["label"]: r for r in summarise(pts, runs)}
    assert rows["manual"]["auto_outside_pilot_window_share"] == 0.0  # no action at all
    assert [k for k, r in rows.items() if r["frontier"]] == ["manual", "continuous", "a", "b"]
    shot = moonshot(list(rows.values()))
    assert shot["best_within_5pct"] == "b" and not shot["reached"]
    runs.append(_run("d", MOONSHOT_OUTSIDE, 0.05))
    pts.append(SimpleNamespace(label="d", law="D", setting="-"))
    assert moonshot(summarise(pts, runs))["reached"]
