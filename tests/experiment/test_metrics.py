"""Crossing-experiment metrics on synthetic arrays with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.experiment import metrics as m
from lab.experiment import targets
from lab.experiment.crossing import PHASE_CODE, FlightLog
from lab.pilots.synthetic import TargetRing
from schemas.common import Mode
from services.common.vehicle import VehicleParams
from services.controller.params import ControllerParams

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


def test_no_dominant_frequency_in_a_flat_spectrum_or_a_trend():
    # white noise mostly has no distinct peak (on raw bins nearly every record would have one)
    found = [math.isfinite(m.dominant_frequency_hz(np.random.default_rng(s).standard_normal(2500),
                                                   100.0)) for s in range(100)]
    assert sum(found) <= 15
    t = np.arange(0, 30, 0.01)
    # a drift is detrended away: the 0.7 Hz swing underneath is found, not the drift's leakage
    x = 0.5 * t + 0.05 * np.sin(2 * math.pi * 0.7 * t)
    assert m.dominant_frequency_hz(x, 100.0) == pytest.approx(0.7, abs=0.02)
    assert math.isnan(m.dominant_frequency_hz(0.5 * t, 100.0))  # a pure ramp: nothing left


def test_swing_band_power_share():
    t = np.arange(0, 30, 0.01)
    swing = np.sin(2 * math.pi * 0.7 * t)
    slow = np.sin(2 * math.pi * 0.2 * t)
    assert m.band_power_share(swing, 100.0) == pytest.approx(1.0, abs=0.01)
    assert m.band_power_share(slow, 100.0) == pytest.approx(0.0, abs=0.01)
    assert m.band_power_share(swing + slow, 100.0) == pytest.approx(0.5, abs=0.02)
    assert math.isnan(m.band_power_share(np.zeros(100), 100.0))


def test_windows_after_events():
    t = np.round(np.arange(0, 2, 0.01), 10)
    w = m.windows_after(t, np.array([0.2, 0.5, 0.55, 1.5]))
    expect = ((t >= 0.2) & (t < 0.4)) | ((t >= 0.5) & (t < 0.75)) | ((t >= 1.5) & (t < 1.7))
    np.testing.assert_array_equal(w, expect)
    assert not m.windows_after(t, np.zeros(0)).any()


def test_stick_events_are_the_experiments_own_rule():
    t = np.round(np.arange(0, 3, 0.01), 10)
    sticks = np.zeros((t.size, 4))
    sticks[t >= 0.5, 0] = 0.5  # a step: one event, at its own time
    sticks[t >= 1.5] = 0.0  # back to neutral: an event
    rng = np.random.default_rng(0)
    tremor = 0.02 * np.sin(2 * math.pi * 10.0 * t) + 0.002 * rng.standard_normal(t.size)
    sticks[:, 3] += np.where(t >= 2.0, tremor, 0.0)  # 10 Hz tremor of 0.02: no event
    armed = t >= 0.2
    events = m.stick_events(t, sticks, armed)
    assert t[events].tolist() == pytest.approx([0.2, 0.5, 1.5])  # arming is an event
    # a slow drift fires every 0.05 of travel (a stated limit)
    drift = np.zeros((t.size, 4))
    drift[:, 1] = 0.1 * t
    assert np.sum(m.stick_events(t, drift, np.ones(t.size, dtype=bool))) == 1 + 5
    assert not m.stick_events(t, sticks, np.zeros(t.size, dtype=bool)).any()


def test_oscillating_part_removes_the_turn_keeps_the_swing():
    rate = 100.0
    t = np.arange(0, 30, 1 / rate)
    turn = np.full(t.size, 0.2)
    swing = 0.05 * np.sin(2 * math.pi * t / m.SWING_PERIOD_S)
    osc = m.oscillating_part(turn + swing, rate)
    inner = (t > 2) & (t < 28)
    assert m.rms(osc[inner]) == pytest.approx(m.rms(swing[inner]), rel=0.02)
    assert m.rms(m.oscillating_part(turn, rate)) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(m.centred_mean(np.arange(5.0), 3), [0.5, 1, 2, 3, 3.5])
    np.testing.assert_allclose(m.trailing_mean(np.arange(4.0), 2), [0, 0.5, 1.5, 2.5])
    np.testing.assert_allclose(m.running_median(np.array([0, 9, 0, 0, 5, 5, 5.0]), 3),
                               [0, 0, 0, 0, 5, 5, 5])


def test_release_measures():
    t = np.round(np.arange(0, 12, 0.01), 10)
    pitch = np.radians(1.0) * np.sin(2 * math.pi * t / m.SWING_PERIOD_S) * np.exp(-t / 3)
    wz = np.where(t > 5.0, 0.01, 0.3)
    swing, peak = m.release_measures(t, pitch, wz, 2.0)
    sel = (t >= 5.0) & (t <= 5.0 + m.SWING_PERIOD_S)
    assert swing == pytest.approx(np.degrees(0.5 * (pitch[sel].max() - pitch[sel].min())))
    assert 0.1 < swing < 0.2 and peak == pytest.approx(0.3)  # 5.0 itself is still 0.3
    assert m.release_measures(t, pitch, wz, 8.0) == (None, None)  # too late in the log
    assert m.release_measures(t, pitch, wz, None) == (None, None)


def test_window_stats_counts_windows_with_a_stabilising_phase():
    phase = np.array([IDLE, BAL, STAB, BAL, BAL, STAB, IDLE, BAL, IDLE, BAL, STAB])
    count = np.array([0, 1, 1, 2, 3, 3, 3, 4, 4, 4, 4])
    # windows: 1 (stab), 2 (preempted in balancing), 3 (stab), 4 (balancing only), 4 again after
    # an IDLE gap (stab): a gap starts a new one even with the same count
    assert m.window_stats(phase, count) == (5, 3)
    assert m.window_stats(np.zeros(4, dtype=int), np.zeros(4, dtype=int)) == (0, 0)


def test_lagged_torque_impulse():
    t = np.round(np.arange(0, 1, 0.01), 10)
    torque = np.where((t >= 0.1) & (t < 0.2), 1.0, 0.0)  # a 100 ms push of 1 N m
    imp = m.lagged_torque_impulse(t, torque, 0.05)
    # the whole 0.1 N m s arrives eventually, 0.1 - 0.05 (1 - e^-2) of it inside the push
    assert np.sum(imp) == pytest.approx(0.1 * (1 - math.exp(-0.8 / 0.05)) + 0.0, rel=1e-3)
    inside = np.sum(imp[(t >= 0.1) & (t < 0.2)])
    assert inside == pytest.approx(0.1 - 0.05 * (1 - math.exp(-2.0)), rel=1e-9)
    np.testing.assert_allclose(m.lagged_torque_impulse(t, torque, 0.0)[:-1],
                               np.abs(torque[:-1]) * 0.01)
    # a reversal: |torque| is integrated through the zero crossing, not cancelled
    rev = np.where(t < 0.3, 1.0, -1.0)
    imp = m.lagged_torque_impulse(t, rev, 0.05)
    assert np.all(imp[:-1] > 0.0)
    phase = np.where((t >= 0.1) & (t < 0.2), STAB, IDLE)
    stab, human = m.delivered_impulse_shares(m.lagged_torque_impulse(t, torque, 0.05), phase,
                                             np.ones(t.size, dtype=bool))
    assert stab == pytest.approx(0.05 * (1 - math.exp(-2.0)) / 0.1, rel=1e-3) and human == 0.0
    assert m.delivered_impulse_shares(np.zeros(t.size), phase, phase == STAB) == (None, None)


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
    thr[2, :] = -0.05
    thr[3, 0] = 1e-9  # below the tolerance
    auto = m.automatic_action(thr, man, np.array([True, True, True, True]))
    assert auto.tolist() == [False, True, True, False]
    assert not m.automatic_action(thr, man, np.zeros(4, dtype=bool)).any()
    amount = m.automatic_action_amount(thr, man, np.array([True, True, True, False]))
    np.testing.assert_allclose(amount, [0.0, 0.1, 0.3, 0.0])


def test_yaw_authority_limit_matches_the_physics_note():
    v, p = VehicleParams(), ControllerParams()
    zero = m.yaw_authority_limit_rad_s(v, p, 0.0)
    half = m.yaw_authority_limit_rad_s(v, p, 0.5)
    assert zero == pytest.approx(0.1, rel=0.2)  # "~0.1 rad/s at zero surge" in 100 ms
    assert half < zero
    # ASSIST commands planar_authority_fraction of MANUAL's surge force: more yaw left
    assist = m.yaw_authority_limit_rad_s(v, p, 0.5, Mode.ASSIST)
    assert half < assist < zero
    assert m.yaw_authority_limit_rad_s(v, p, 0.0, Mode.ASSIST) == zero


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
    assert r.auto_outside_pilot_window_share is None and r.automatic_action_steps == 0
    assert r.whole_rms_omega_z_rad_s == pytest.approx(0.05)  # the whole span, to 10 s
    assert r.osc_rms_omega_z_rad_s == pytest.approx(0.0, abs=1e-12)
    assert r.release_pitch_swing_deg is None  # no pitch and no release in this log
    assert 0.0 < r.omega_y_swing_band_share < 0.6  # 0.5 Hz sits on the band's lower edge
    assert r.mean_surge_norm == pytest.approx(0.5)


def test_run_metrics_measures_automatic_action_against_the_rest_twin():
    lg = _log(Mode.CONTINUOUS, passed=9.0)
    lg.rest_throttle = np.zeros_like(lg.throttle)
    lg.throttle = np.zeros_like(lg.throttle)
    lg.throttle[lg.t >= 2.0, 0] = 0.1  # acting from 2 s, both windows cover 3.0-3.2 s only
    lg.pilot_events_t_s = np.array([3.0])
    r = m.run_metrics(lg)
    acting = int(np.sum(lg.t >= 2.0))
    assert r.automatic_action_steps == acting
    assert r.automatic_action_amount == pytest.approx(0.1 * acting)
    assert r.auto_outside_pilot_window_share == pytest.approx(1 - 20 / acting)
    assert r.auto_outside_pilot_window_steps_share == pytest.approx(1 - 20 / acting)
    assert r.pilot_events == 1
    # the old measure (against MANUAL's shadow) sees the same difference here
    assert r.differs_from_manual_outside_stick_window_steps_share is not None


def test_aggregates_and_targets_are_reported_honestly():
    runs = []
    for seed in range(2):
        for mode, scale in ((Mode.MANUAL, 1.0), (Mode.ASSIST, 0.2)):
            lg = _log(mode, passed=9.0)
            lg.seed = seed
            lg.rate = lg.rate * scale
            runs.append(m.run_metrics(lg))
    agg = targets.aggregate(runs, candidate="assist")
    vs = agg["kinds"]["discrete"]["comparisons"]["assist_vs_manual"]
    assert vs["pairs"] == 2
    assert vs["median_rms_omega_z_rad_s_ratio"] == pytest.approx(0.2)
    assert vs["median_time_ratio"] == pytest.approx(1.0)
    by_name = {t["name"]: t for t in agg["kinds"]["discrete"]["targets"]}
    assert by_name["ASSIST / MANUAL: RMS omega_z (median ratio)"]["status"] == "met"
    assert by_name["ASSIST vs MANUAL: RMS omega_y reduction (median)"]["status"] == "met"
    # no window in these logs: not applicable, not a fake pass
    assert by_name["ASSIST: windows whose stabilising phase runs (pooled)"]["status"] == "n/a"
    # the rate is constant 0.05 rad/s: the oscillating part is 0 in both, no ratio
    name = "ASSIST / MANUAL: RMS of the oscillating part of omega_z (median ratio)"
    assert by_name[name]["measured"] is None and by_name[name]["status"] == "n/a"
    # a miss is reported as one
    worse = [m.run_metrics(_log(Mode.MANUAL, passed=9.0)), m.run_metrics(_log(Mode.ASSIST, 9.0))]
    agg_worse = targets.aggregate(worse, "assist")
    by_name = {t["name"]: t for t in agg_worse["kinds"]["discrete"]["targets"]}
    assert by_name["ASSIST / MANUAL: RMS omega_z (median ratio)"]["status"] == "MISSED"


def test_window_end_rates_with_the_window_command_yaw():
    phase = np.array([IDLE, BAL, STAB, IDLE, BAL, STAB, IDLE])
    count = np.array([0, 1, 1, 1, 2, 2, 2])
    wz = np.array([0, 0, 0, 0.2, 0, 0, 0.01])
    yaw = np.array([0, 0.5, 0.5, 0.5, 0, 0, 0])
    ends = m.window_end_rates(phase, count, wz, yaw)
    np.testing.assert_allclose(ends, [[0.2, 0.5], [0.01, 0.0]])


def test_settled_slow_needs_the_whole_allowance_slow():
    t = np.arange(0.0, 2.0, 0.1)
    slow = np.ones(t.size, dtype=bool)
    slow[5] = False  # a fast sample at t = 0.5 s
    s = m.settled_slow(t, slow, 0.4)
    assert s[:5].all()  # slow since the log began
    assert not s[5:9].any()  # within 0.4 s after the fast sample (0.5 .. 0.8 s)
    assert s[9:].all()  # 0.9 s on: 0.4 s since it
    assert not m.settled_slow(t, ~slow, 0.4)[6]  # a fast sample itself is never settled
