"""physics.md acceptance 1 and 2: the free pitch swing and the nose-up trim under forward force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DT_S

from lab.physics.scenarios import (
    forward_step,
    free_swing,
    oscillation_metrics,
    predicted_trim_pitch_rad,
    simulate,
    thruster_plane_wrench,
)
from services.common.vehicle import VehicleParams
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState


@pytest.mark.parametrize("pitch0_deg", [10.0, 2.0])
def test_free_swing_frequency_and_damping(params: VehicleParams, pitch0_deg: float) -> None:
    # Given the blimp pitched and released from rest with no thrust
    traj = free_swing(BlimpModel(params), math.radians(pitch0_deg), duration_s=20.0, dt_s=DT_S)
    # Then it swings at ~0.700 Hz with a damping ratio of ~0.019
    freq_hz, zeta = oscillation_metrics(traj.t_s, traj.euler_rad[:, 1])
    assert 0.68 <= freq_hz <= 0.73
    assert freq_hz == pytest.approx(0.700, abs=0.005)
    assert 0.015 <= zeta <= 0.025


def test_free_swing_amplitude_e_folds_in_about_12_s(params: VehicleParams) -> None:
    traj = free_swing(BlimpModel(params), math.radians(10.0), duration_s=20.0, dt_s=DT_S)
    pitch = traj.euler_rad[:, 1]
    window = round(1.43 / DT_S)  # one period
    first = np.abs(pitch[:window]).max()
    at_11_8 = np.abs(pitch[round(11.8 / DT_S) - window // 2 : round(11.8 / DT_S) + window // 2])
    assert at_11_8.max() / first == pytest.approx(math.exp(-1.0), rel=0.08)


def test_swing_stays_in_the_pitch_plane(params: VehicleParams) -> None:
    traj = free_swing(BlimpModel(params), math.radians(10.0), duration_s=10.0, dt_s=DT_S)
    assert np.abs(traj.euler_rad[:, [0, 2]]).max() < 1e-12
    assert np.abs(traj.p_m[:, 1]).max() < 1e-12


@pytest.mark.parametrize("force_n", [0.01, 0.02, 0.04])
def test_trim_pitch_matches_the_paper_balance_without_descent_term(
    params_no_descent: VehicleParams, force_n: float
) -> None:
    # Given a constant forward force at the thruster plane and k_B = 0
    p = params_no_descent
    wrench = thruster_plane_wrench(p, (force_n, 0.0, 0.0))
    # When the swing has rung out (120 s is ~10 e-folds)
    traj = simulate(BlimpModel(p), BlimpState.make(), 120.0, DT_S, extra_body_wrench=wrench)
    # Then sin(theta0) = F r2 / (m g r1) within 1%
    theta0 = traj.euler_rad[-1, 1]
    assert theta0 == pytest.approx(predicted_trim_pitch_rad(p, force_n), rel=0.01)
    assert p.r2_m / (p.mass_kg * p.g_m_s2 * p.r1_m) == pytest.approx(2.186, rel=1e-3)


def test_trim_pitch_with_default_descent_term_is_within_3_percent(params: VehicleParams) -> None:
    wrench = thruster_plane_wrench(params, (0.02, 0.0, 0.0))
    traj = simulate(BlimpModel(params), BlimpState.make(), 120.0, DT_S, extra_body_wrench=wrench)
    ratio = traj.euler_rad[-1, 1] / predicted_trim_pitch_rad(params, 0.02)
    # The slow body-axis sink adds a small nose-up Munk moment: about +2.7% at 0.02 N.
    assert 1.0 < ratio < 1.03


def test_trim_pitch_does_not_depend_on_the_drag_law(params_no_descent: VehicleParams) -> None:
    linear_only = params_no_descent.model_copy(update={"quadratic_drag_n_s2_m2": (0.0, 0.0, 0.0)})
    thetas = []
    for p in (params_no_descent, linear_only):
        wrench = thruster_plane_wrench(p, (0.02, 0.0, 0.0))
        traj = simulate(BlimpModel(p), BlimpState.make(), 150.0, DT_S, extra_body_wrench=wrench)
        thetas.append(traj.euler_rad[-1, 1])
    assert thetas[0] == pytest.approx(thetas[1], rel=0.01)


def test_forward_step_with_motors_overshoots_then_rings(params: VehicleParams) -> None:
    # Given motors 0 and 1 commanded for 0.02 N forward (through the 50 ms motor lag)
    traj = forward_step(BlimpModel(params), 0.02, duration_s=20.0, dt_s=DT_S)
    pitch_deg = np.degrees(traj.euler_rad[:, 1])
    first = round(1.4 / DT_S)
    k_peak = int(np.argmax(pitch_deg[:first]))
    # Then the nose comes up to a first peak of ~3.6 degrees at ~0.72 s (lag adds ~0.05 s) ...
    assert pitch_deg[k_peak] == pytest.approx(3.6, abs=0.15)
    assert 0.70 <= traj.t_s[k_peak] <= 0.80
    # ... and rings at the swing frequency about theta0 = 2.5 degrees.
    freq_hz, _ = oscillation_metrics(traj.t_s, traj.euler_rad[:, 1], equilibrium=math.radians(2.5))
    assert freq_hz == pytest.approx(0.70, abs=0.01)
    assert np.mean(pitch_deg[-round(1.43 / DT_S) :]) == pytest.approx(2.5, rel=0.05)
