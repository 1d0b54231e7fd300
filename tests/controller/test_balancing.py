"""The balancing controller's PID: the paper's sign, anti-windup, output limits, resets, dt = 0."""

from __future__ import annotations

import math

import pytest

from services.controller.balancing import AxisPid, BalancingController


def test_sign_follows_the_paper():
    # delta_f = -Kp e - Ki int(e) - Kd e_dot: nose above target -> less forward force.
    pid = AxisPid(kp=1.0, ki=0.0, kd=0.5, integrator_limit=1.0, output_limit=10.0)
    assert pid.update(0.1, 0.0, 0.01) == pytest.approx(-0.1)
    assert pid.update(0.0, 0.2, 0.01) == pytest.approx(-0.1)


def test_integrator_is_clamped():
    pid = AxisPid(kp=0.0, ki=1.0, kd=0.0, integrator_limit=0.02, output_limit=1.0)
    for _ in range(1000):
        out = pid.update(0.5, 0.0, 0.01)
    assert pid.integral == pytest.approx(0.02)
    assert out == pytest.approx(-0.02)


def test_conditional_integration_stops_windup_at_the_output_limit():
    pid = AxisPid(kp=1.0, ki=1.0, kd=0.0, integrator_limit=10.0, output_limit=0.05)
    for _ in range(500):  # a large error saturates the output for 5 s
        assert pid.update(1.0, 0.0, 0.01) == pytest.approx(-0.05)
    assert abs(pid.integral) < 0.02  # it stopped integrating once saturated
    # When the error reverses the output leaves the limit at once (no wound-up integral).
    assert pid.update(-0.1, 0.0, 0.01) > 0.0


def test_downstream_saturation_freezes_integration_in_the_saturating_direction():
    pid = AxisPid(kp=0.0, ki=1.0, kd=0.0, integrator_limit=1.0, output_limit=1.0)
    pid.update(-0.1, 0.0, 1.0, saturated_sign=+1.0)  # wants more +force, mixer maxed out
    assert pid.integral == 0.0
    pid.update(+0.1, 0.0, 1.0, saturated_sign=+1.0)  # wants less: allowed
    assert pid.integral == pytest.approx(0.1)


def test_dt_zero_integrates_nothing():
    pid = AxisPid(kp=0.0, ki=1.0, kd=0.0, integrator_limit=1.0, output_limit=1.0)
    pid.update(0.3, 0.0, 0.0)
    assert pid.integral == 0.0


def test_output_limit_and_reset():
    pid = AxisPid(kp=10.0, ki=1.0, kd=0.0, integrator_limit=1.0, output_limit=0.06)
    assert pid.update(-1.0, 0.0, 0.01) == pytest.approx(0.06)
    pid.reset()
    assert pid.integral == 0.0


def test_theta0_from_surge_and_roll_target_from_sway():
    b = BalancingController(0.6, 0.3, 0.45, 0.02, 0.06, theta0_per_surge_rad=0.16)
    assert b.targets_rad(0.5, 0.0) == pytest.approx((0.08, 0.0))
    # A rightward force under the CB rolls the blimp left (negative roll).
    assert b.targets_rad(0.0, 0.5) == pytest.approx((0.0, -0.08))


def test_sway_uses_the_same_law_on_roll():
    b = BalancingController(1.0, 0.0, 0.5, 0.02, 1.0, theta0_per_surge_rad=0.2)
    # Rolled further left than the sway target (too much lean to +y): less +y force,
    # mirroring pitch above target giving less +x force.
    out = b.update(0.0, 0.5, 0.0, -0.2, 0.0, 0.0, 0.01)
    mirror = b.update(0.5, 0.0, 0.2, 0.0, 0.0, 0.0, 0.01)
    assert out.delta_fy_n == pytest.approx(-0.1)
    assert mirror.delta_fx_n == pytest.approx(-0.1)
    assert out.roll_error_rad == pytest.approx(-0.1)


def test_pitch_rate_term_damps():
    b = BalancingController(0.0, 0.0, 0.45, 0.02, 1.0, 0.16)
    nose_rising = b.update(0.0, 0.0, 0.0, 0.0, math.radians(10.0), 0.0, 0.01)
    assert nose_rising.delta_fx_n < 0.0
