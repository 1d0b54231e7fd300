"""The bang-bang stabiliser: sign, deadband + hysteresis (no chatter on noise), lag anticipation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.controller.stabiliser import BangBangStabiliser, YawLagModel

U = 0.0063


def test_pushes_against_the_rotation():
    s = BangBangStabiliser(deadband_rad_s=0.01, hysteresis_rad_s=0.01)
    assert s.update(0.1, 0.0, U) == -U
    s.reset()
    assert s.update(-0.1, 0.0, U) == +U


def test_deadband_and_hysteresis():
    s = BangBangStabiliser(deadband_rad_s=0.01, hysteresis_rad_s=0.01)
    assert s.update(0.015, 0.0, U) == 0.0  # inside db + hyst: does not start
    assert s.update(0.025, 0.0, U) == -U  # starts
    assert s.update(0.015, 0.0, U) == -U  # keeps pushing inside the hysteresis band
    assert s.update(0.009, 0.0, U) == 0.0  # stops inside the deadband
    assert s.update(0.015, 0.0, U) == 0.0  # and does not restart in the band


def test_overshoot_inside_the_band_stops_rather_than_pushing_on():
    s = BangBangStabiliser(deadband_rad_s=0.01, hysteresis_rad_s=0.01)
    s.update(0.05, 0.0, U)
    assert s.update(-0.015, 0.0, U) == 0.0
    assert s.update(-0.025, 0.0, U) == +U


def _transitions(out: list[float]) -> int:
    return sum(a != b for a, b in zip(out, out[1:], strict=False))


@pytest.mark.parametrize("level_rad_s", [0.0, 0.005, -0.008, 0.013, -0.012])
def test_no_chatter_on_gyro_noise(level_rad_s):
    # The simulated gyro's noise is ~0.0017 rad/s per sample at 100 Hz. With the true rate
    # inside deadband + hysteresis and 4 sigma from the switch-on level, 10 000 noisy samples
    # toggle the output at most once (a push that was on may end; nothing restarts it).
    rng = np.random.default_rng(0)
    s = BangBangStabiliser(deadband_rad_s=0.01, hysteresis_rad_s=0.01)
    for start_pushing in (False, True):
        s.reset()
        if start_pushing:
            s.update(math.copysign(0.05, level_rad_s or 1.0), 0.0, U)
        out = [
            s.update(level_rad_s + 0.0017 * rng.standard_normal(), 0.0, U) for _ in range(10_000)
        ]
        assert _transitions(out) <= 1
        assert out[-1] == 0.0


def test_plain_sign_law_would_chatter_the_schmitt_trigger_does_not():
    rng = np.random.default_rng(0)
    noise = 0.0017 * rng.standard_normal(10_000)
    plain = BangBangStabiliser(deadband_rad_s=0.0, hysteresis_rad_s=0.0)
    assert _transitions([plain.update(n, 0.0, U) for n in noise]) > 1000
    # Worst case for the trigger: the true rate in the middle of the hysteresis band, 3 sigma
    # from both switching levels. It still switches at under 0.5 % of the samples.
    s = BangBangStabiliser(deadband_rad_s=0.01, hysteresis_rad_s=0.01)
    assert _transitions([s.update(0.015 + n, 0.0, U) for n in noise]) < 50


def test_pushes_steadily_above_the_band():
    rng = np.random.default_rng(1)
    s = BangBangStabiliser(deadband_rad_s=0.01, hysteresis_rad_s=0.01)
    out = [s.update(0.05 + 0.0017 * rng.standard_normal(), 0.0, U) for _ in range(1000)]
    assert all(o == -U for o in out)


def test_anticipation_lets_go_early():
    s = BangBangStabiliser(0.01, 0.01)
    assert s.update(0.05, 0.0, U) == -U
    # The torque still in the motors will remove 0.045 rad/s: stop now.
    assert s.update(0.05, -0.045, U) == 0.0


def test_lag_model_is_the_exact_first_order_step():
    lag = YawLagModel(tau_s=0.05)
    for _ in range(10):
        lag.update(U, 0.01)
    assert lag.torque_n_m == pytest.approx(U * (1.0 - math.exp(-0.1 / 0.05)))
    assert lag.update(0.0, 0.0) == lag.torque_n_m  # dt = 0 changes nothing
    iz = 0.005821
    assert lag.pending_rate_rad_s(iz) == pytest.approx(lag.torque_n_m * 0.05 / iz)


def test_lag_model_off():
    lag = YawLagModel(tau_s=0.0)
    assert lag.update(U, 0.01) == U
    assert lag.pending_rate_rad_s(0.0058) == 0.0
