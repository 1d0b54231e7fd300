"""Crossing-experiment metrics on synthetic arrays with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas.common import Mode
from services.common.vehicle import VehicleParams
from services.controller.params import ControllerParams
from services.experiment import metrics as m
from services.experiment.crossing import PHASE_CODE, FlightLog
from services.pilot.synthetic import TargetRing

IDLE, BAL, STAB = (PHASE_CODE[p] for p in sorted(PHASE_CODE, key=PHASE_CODE.get))


def test_rms_and_peak_of_a_sinusoid():
    t = np.arange(0, 20, 0.01)
    x = 0.3 * np.sin(2 * math.pi * 0.7 * t)
    assert m.rms(x) == pytest.approx(0.3 / math.sqrt(2), rel=1e-3)
    assert m.peak_abs(x) == pytest.approx(0.3, rel=1e-3)


@pytest.mark.parametrize("f_hz", [0.18, 0.7, 2.3])
def test_dominant_frequency_of_a_sinusoid_with_offset_and_noise(f_hz):
    rng = np.random.default_rng(0)
    t = np.arange(0, 30, 0.01)
    x = 0.5 + np.sin(2 * math.pi * f_hz * t) + 0.1 * rng.standard_normal(t.size)
    assert m.dominant_frequency_hz(x, 100.0) == pytest.approx(f_hz, abs=0.02)


def test_dominant_frequency_of_nothing_is_nan():
    assert math.isnan(m.dominant_frequency_hz(np.zeros(100), 100.0))
    assert math.isnan(m.dominant_frequency_hz(np.ones(3), 100.0))


def test_path_length_and_heading_change():
    p = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 2]], dtype=float)
    assert m.path_length_m(p) == pytest.approx(7.0)
    yaw = np.array([3.0, 3.1, -3.1, -3.0])  # through +-pi: unwrapped, not a 6 rad jump
    assert m.heading_change_rad(yaw) == pytest.approx(2 * math.pi - 6.0)


def test_window_end_rates_counts_closed_and_preempted_windows():
    phase = np.array([IDLE, BAL, STAB, STAB, IDLE, BAL, STAB, BAL, STAB, IDLE])
    count = np.array([0, 1, 1, 1, 1, 2, 2, 3, 3, 3])
    wz = np.array([0, 0, 0, 0, 0.01, 0, 0, 0.2, 0, -0.07])
    ends = m.window_end_rates(phase, count, wz)
    np.testing.assert_allclose(ends, [0.01, 0.2, 0.07])  # closed, preempted, closed


def test_stabiliser_outside_share_and_automatic_action():
    phase = np.array([IDLE, STAB, STAB, IDLE])
    assert m.stabiliser_outside_share(phase, np.array([0.0, 1e-3, -1e-3, 0.0])) == 0.0
    assert m.stabiliser_outside_share(phase, np.array([1e-3, 1e-3, 0.0, 0.0])) == 0.5
    assert m.stabiliser_outside_share(phase, np.zeros(4)) is None
    thr = np.zeros((4, 6))
    man = np.zeros((4, 6))
    thr[1, 2] = 0.1
    thr[3, 0] = 1e-9  # below the tolerance
    auto = m.automatic_action(thr, man, np.array([True, True, True, True]))
    assert auto.tolist() == [False, True, False, False]
    assert not m.automatic_action(thr, man, np.zeros(4, dtype=bool)).any()


def test_yaw_authority_limit_matches_the_physics_note():
    v, p = VehicleParams(), ControllerParams()
    zero = m.yaw_authority_limit_rad_s(v, p, 0.0)
    half = m.yaw_authority_limit_rad_s(v, p, 0.5)
    assert zero == pytest.approx(0.1, rel=0.2)  # "~0.1 rad/s at zero surge" in 100 ms
    assert half < zero


def _log(mode: Mode, passed: float | None) -> FlightLog:
    t = np.arange(0, 10, 0.01)
    n = t.size
    pos = np.stack([0.1 * t, np.zeros(n), np.full(n, -1.5)], axis=1)
    rate = np.stack([np.zeros(n), 0.1 * np.sin(2 * math.pi * 0.5 * t),
                     0.05 * np.ones(n)], axis=1)
    armed = t >= 1.0
    return FlightLog(
        participant=1, mode=mode, seed=0, transport="test", t=t, position=pos,
        yaw=0.05 * t, rate=rate, velocity_body=np.zeros((n, 3)),
        sticks=np.tile([0.5, 0, 0, 0], (n, 1)), armed=armed, phase=np.zeros(n, dtype=int),
        window_count=np.zeros(n, dtype=int), command_yaw=np.zeros(n),
        stabiliser_torque=np.zeros(n),
        throttle=np.zeros((n, 6)), manual_throttle=np.zeros((n, 6)), gyro=rate.copy(),
        passed_t_s=passed, ring=TargetRing(centre_ned_m=(0.9, 0, -1.5), radius_m=0.5))


def test_run_metrics_span_arming_to_pass():
    r = m.run_metrics(_log(Mode.MANUAL, passed=9.0))
    assert r.passed and r.time_to_pass_s == pytest.approx(8.0)
    assert r.flight_time_s == pytest.approx(8.0)
    assert r.path_length_m == pytest.approx(0.8, rel=1e-6)
    assert r.rms_omega_z_rad_s == pytest.approx(0.05)
    assert r.turning_floor_rad_s == pytest.approx(0.05, rel=1e-6)
    assert r.dominant_omega_y_hz == pytest.approx(0.5, abs=0.03)
    assert r.windows == 0 and r.windows_end_below_threshold_share is None
    assert r.automatic_action_outside_window_share is None
    assert r.mean_surge_norm == pytest.approx(0.5)


def test_aggregates_and_targets_are_reported_honestly():
    runs = []
    for seed in range(2):
        for mode, scale in ((Mode.MANUAL, 1.0), (Mode.ASSIST, 0.2)):
            lg = _log(mode, passed=9.0)
            lg.seed = seed
            lg.rate = lg.rate * scale
            runs.append(m.run_metrics(lg))
    agg = m.aggregate(runs)
    vs = agg["assist_vs_manual"]
    assert vs["pairs"] == 2
    assert vs["median_rms_omega_z_ratio"] == pytest.approx(0.2)
    assert vs["median_time_ratio"] == pytest.approx(1.0)
    by_name = {t["name"]: t for t in agg["targets"]}
    assert by_name["median RMS omega_z ratio ASSIST/MANUAL"]["status"] == "PASS"
    # no window and no stabiliser activity in these logs: not applicable, not a fake PASS
    assert by_name["stabiliser activity outside window (ASSIST, max share)"]["status"] == "n/a"


def test_window_end_rates_with_the_window_command_yaw():
    phase = np.array([IDLE, BAL, STAB, IDLE, BAL, STAB, IDLE])
    count = np.array([0, 1, 1, 1, 2, 2, 2])
    wz = np.array([0, 0, 0, 0.2, 0, 0, 0.01])
    yaw = np.array([0, 0.5, 0.5, 0.5, 0, 0, 0])
    ends = m.window_end_rates(phase, count, wz, yaw)
    np.testing.assert_allclose(ends, [[0.2, 0.5], [0.01, 0.0]])
