"""The mixer: exact when feasible, translation before yaw, saturation reported, verticals for Fz."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.common.vehicle import (
    VehicleParams,
    allocation_matrix,
    command_to_thrust_n,
    thrust_limits_n,
    thrust_to_command_norm,
)
from services.controller.mixer import Mixer

V = VehicleParams()
MIX = Mixer(V)
A = allocation_matrix(V)
LO, HI = thrust_limits_n(V)
ROWS = [0, 1, 2, 5]  # Fx, Fy, Fz, Mz


def wrench(thrust) -> np.ndarray:
    return (A @ np.asarray(thrust))[ROWS]


def test_full_authority_matches_the_geometry():
    t = V.tmax_h_n
    assert MIX.fx_max_n == pytest.approx(math.sqrt(2.0) * t)  # two corners at 45 degrees
    assert MIX.fy_max_n == pytest.approx(math.sqrt(2.0) * t)
    assert MIX.mz_max_n_m == pytest.approx(2.0 * t * V.r3_m)  # physics.md: ~0.0063 N m
    assert MIX.fz_up_max_n == pytest.approx(2 * V.tmax_v_up_n)


def test_neutral_demand_is_all_motors_off():
    r = MIX.mix(0.0, 0.0, 0.0, 0.0)
    assert r.throttle_norm == (0.0,) * 6 and not r.saturated


def test_pure_forward_uses_the_front_pair():
    r = MIX.mix(0.05, 0.0, 0.0, 0.0)
    assert r.thrust_n[2] == r.thrust_n[3] == 0.0
    assert r.thrust_n[0] == pytest.approx(r.thrust_n[1])


@settings(max_examples=300, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 0.999))
def test_exact_when_feasible(ax, ay, az, am, scale):
    # Build a feasible demand from random in-range thrusts, then ask for it back.
    rng_t = np.array([abs(ax), abs(ay), abs(az), abs(am)]) * V.tmax_h_n * scale
    vert = az * scale * V.tmax_v_dn_n
    t = np.concatenate([rng_t, [vert, vert]])
    fx, fy, fz, mz = wrench(t)
    r = MIX.mix(fx, fy, fz, mz)
    assert not r.saturated
    np.testing.assert_allclose(wrench(r.thrust_n), [fx, fy, fz, mz], atol=1e-12)
    assert np.all(np.array(r.thrust_n) >= LO - 1e-15) and np.all(np.array(r.thrust_n) <= HI)
    np.testing.assert_allclose(r.thrust_n, command_to_thrust_n(V, np.array(r.throttle_norm)))
    np.testing.assert_allclose(r.throttle_norm, thrust_to_command_norm(V, np.array(r.thrust_n)))


def test_exact_on_random_feasible_demands():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        t = np.concatenate([rng.uniform(0, V.tmax_h_n, 4), np.full(2, rng.uniform(-0.018, 0.045))])
        d = wrench(t)
        r = MIX.mix(*d)
        assert not r.saturated
        np.testing.assert_allclose(wrench(r.thrust_n), d, atol=1e-12)
        assert (r.fx_n, r.fy_n, r.fz_n, r.mz_n_m) == pytest.approx(tuple(d), abs=1e-12)


def test_yaw_authority_is_what_translation_leaves():
    # Closed form for this X: remaining Mz = r3 (2 Tmax - max(|a|, |b|)), a, b = F / sin45.
    for fx, fy in [(0.0, 0.0), (0.042, 0.0), (0.0, -0.03), (0.02, 0.03), (0.084, 0.0)]:
        a, b = fx * math.sqrt(2.0), fy * math.sqrt(2.0)
        expect = V.r3_m * max(2 * V.tmax_h_n - max(abs(a), abs(b)), 0.0)
        assert MIX.yaw_authority_n_m(fx, fy) == pytest.approx(expect, abs=1e-12)
    half = MIX.yaw_authority_n_m(0.5 * MIX.fx_max_n, 0.0)
    assert half == pytest.approx(0.5 * MIX.mz_max_n_m)  # physics.md: half surge, half yaw


def test_translation_has_priority_over_yaw():
    fx = 0.8 * MIX.fx_max_n
    r = MIX.mix(fx, 0.0, 0.0, MIX.mz_max_n_m)  # full yaw asked on top of 80 % surge
    assert r.fx_n == pytest.approx(fx) and r.saturated_yaw and not r.saturated_translation
    assert r.mz_n_m == pytest.approx(r.yaw_authority_n_m)
    np.testing.assert_allclose(wrench(r.thrust_n), [fx, 0.0, 0.0, r.mz_n_m], atol=1e-12)
    # Yaw the other way gets the same authority.
    r2 = MIX.mix(fx, 0.0, 0.0, -MIX.mz_max_n_m)
    assert r2.mz_n_m == pytest.approx(-r.mz_n_m)


def test_infeasible_translation_is_scaled_along_its_direction():
    r = MIX.mix(0.2, 0.1, 0.0, 0.001)
    assert r.saturated and r.saturated_translation
    assert r.fy_n / r.fx_n == pytest.approx(0.5)
    assert r.yaw_authority_n_m == pytest.approx(0.0, abs=1e-12) or r.mz_n_m <= r.yaw_authority_n_m
    np.testing.assert_allclose(wrench(r.thrust_n)[:2], [r.fx_n, r.fy_n], atol=1e-12)
    assert max(r.thrust_n[:4]) == pytest.approx(V.tmax_h_n)


def test_verticals_carry_fz_and_saturate_per_direction():
    up = MIX.mix(0.0, 0.0, -0.05, 0.0)
    assert up.thrust_n[4] == up.thrust_n[5] == pytest.approx(0.025) and not up.saturated
    assert up.throttle_norm[4] == pytest.approx(0.025 / V.tmax_v_up_n)
    down = MIX.mix(0.0, 0.0, 0.1, 0.0)
    assert down.saturated_vertical and down.thrust_n[4] == pytest.approx(-V.tmax_v_dn_n)
    assert down.throttle_norm[4] == pytest.approx(-1.0)
    assert down.fz_n == pytest.approx(2 * V.tmax_v_dn_n)


def test_horizontal_throttles_stay_in_range_for_any_demand():
    rng = np.random.default_rng(2)
    for _ in range(2000):
        r = MIX.mix(*rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.02, 0.02))
        assert all(0.0 <= c <= 1.0 for c in r.throttle_norm[:4])
        assert all(-1.0 <= c <= 1.0 for c in r.throttle_norm[4:])
