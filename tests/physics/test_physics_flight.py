"""physics.md acceptance 3-6: forward-flight descent, yaw spin-down, yaw-swing coupling, hover."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DT_S

from lab.physics.scenarios import Trajectory, forward_step, simulate
from services.common.vehicle import VehicleParams
from services.driver.physics.imu import ImuModel
from services.driver.physics.kinematics import rotation_matrix
from services.driver.physics.model import BlimpModel, rotational_drag_eff_n_m_s
from services.driver.physics.state import BlimpState


def test_forward_flight_descends_slowly_with_default_descent_term(params: VehicleParams) -> None:
    # Given 0.02 N forward from the front motor pair for 60 s
    traj = forward_step(BlimpModel(params), 0.02, duration_s=60.0, dt_s=DT_S)
    # Then it cruises at ~0.45 m/s and has sunk ~0.9 m (z is down)
    assert traj.v_m_s[-1, 0] == pytest.approx(0.45, abs=0.02)
    assert 0.6 < traj.p_m[-1, 2] < 1.2


def test_forward_flight_climbs_without_descent_term(params_no_descent: VehicleParams) -> None:
    traj = forward_step(BlimpModel(params_no_descent), 0.02, duration_s=60.0, dt_s=DT_S)
    # The thrust tilts up with the nose, so a pure rigid-body model climbs in forward flight.
    assert traj.p_m[-1, 2] < -0.5


def test_vertical_velocity_time_constant(params: VehicleParams) -> None:
    p = params.model_copy(update={"quadratic_drag_n_s2_m2": (0.0, 0.0, 0.0)})
    tau_s = (p.mass_kg + p.added_mass_kg[2]) / p.linear_drag_n_s_m[2]
    assert tau_s == pytest.approx(3.7, abs=0.05)
    traj = simulate(BlimpModel(p), BlimpState.make(v_m_s=(0.0, 0.0, 0.1)), tau_s, DT_S / 2)
    assert traj.v_m_s[-1, 2] / 0.1 == pytest.approx(math.exp(-1.0), rel=1e-3)


def test_yaw_spin_down_time_constant(params: VehicleParams) -> None:
    # Given a pure spin with no thrust
    traj = simulate(BlimpModel(params), BlimpState.make(w_rad_s=(0.0, 0.0, 1.0)), 10.0, DT_S)
    r = traj.w_rad_s[:, 2]
    # Then r decays exponentially with Iz / (Dwz + Dvx r3^2) = 5.73 s
    tau_fit_s = -1.0 / np.polyfit(traj.t_s, np.log(r), 1)[0]
    assert tau_fit_s == pytest.approx(5.73, rel=0.02)
    assert np.log(r) == pytest.approx(-traj.t_s / tau_fit_s, abs=1e-6)  # a pure exponential
    # and the r3 term matters: without it the constant would be 5.94 s
    assert params.inertia_cg_kg_m2[2] / params.rotational_drag_n_m_s[2] == pytest.approx(5.94, 0.01)


def test_pure_yaw_couple_in_hover_excites_no_pitch_or_roll(params: VehicleParams) -> None:
    # Motors 1 and 3 together are a pure +yaw couple (vehicle.py's mounting table).
    cmd = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 0.0])
    traj = simulate(BlimpModel(params), BlimpState.make(), 20.0, DT_S, motor_command_norm=cmd)
    assert traj.w_rad_s[-1, 2] > 0.5
    assert np.abs(traj.euler_rad[:, :2]).max() < 1e-9
    assert np.abs(traj.p_m).max() < 1e-9


def test_neutral_buoyancy_holds_altitude_and_accelerometer_reads_minus_g(
    params: VehicleParams,
) -> None:
    model = BlimpModel(params)
    traj = simulate(model, BlimpState.make(p_m=(1.0, 2.0, -1.5)), 60.0, DT_S)
    assert np.abs(traj.p_m[:, 2] + 1.5).max() < 1e-12
    end = traj.state(-1)
    reading = ImuModel(params, ideal=True).sample(end, model.nu_dot(end))
    assert reading.accel_m_s2 == pytest.approx((0.0, 0.0, -params.g_m_s2), abs=1e-12)
    assert reading.gyro_rad_s == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)


def _steady_turn_wrench(p: VehicleParams, u_m_s: float, r_rad_s: float) -> np.ndarray:
    """Forward force (at the thruster plane) and yaw moment holding surge u and yaw rate r.

    In the turn the body slides outward until sideways drag supplies the centripetal force
    (m+mAx) u r; surge must then also beat the Coriolis term (m+mAy) r v.
    """
    lateral_n = r_rad_s * (p.mass_kg + p.added_mass_kg[0]) * u_m_s
    dl, dq = p.linear_drag_n_s_m[1], p.quadratic_drag_n_s2_m2[1]
    v_slip = (-dl + math.sqrt(dl * dl + 4 * dq * lateral_n)) / (2 * dq)
    surge_n = (p.linear_drag_n_s_m[0] * u_m_s + p.quadratic_drag_n_s2_m2[0] * u_m_s**2
               + r_rad_s * (p.mass_kg + p.added_mass_kg[1]) * v_slip)
    wrench = np.array([surge_n, 0.0, 0.0, 0.0, p.r2_m * surge_n, 0.0])
    wrench[5] = rotational_drag_eff_n_m_s(p)[2] * r_rad_s
    return wrench


def test_steady_turn_banks_by_asin_u_r_over_g(params: VehicleParams) -> None:
    # Given a turn at 0.5 m/s surge and 0.5 rad/s, which needs about full forward thrust
    wrench = _steady_turn_wrench(params, 0.5, 0.5)
    full_forward_n = 2 * params.tmax_h_n * math.cos(math.pi / 4)
    assert wrench[0] == pytest.approx(full_forward_n, rel=0.05)
    traj = simulate(BlimpModel(params), BlimpState.make(), 60.0, DT_S, extra_body_wrench=wrench)
    u, r = traj.v_m_s[-1, 0], traj.w_rad_s[-1, 2]
    assert (u, r) == pytest.approx((0.5, 0.5), abs=0.01)
    # Then it banks (gondola outward: positive roll in a right turn) by ~asin(u r / g)
    last_period = round(1.43 / DT_S)
    roll = np.mean(traj.euler_rad[-last_period:, 0])
    assert math.degrees(math.asin(0.5 * 0.5 / params.g_m_s2)) == pytest.approx(1.46, abs=0.01)
    assert roll == pytest.approx(math.asin(u * r / params.g_m_s2), rel=0.1)


def _swing_plane_world_rad(traj: Trajectory, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth (world) of the swing plane, one estimate per swing period (principal axis of
    the horizontal motion of the body z axis), unwrapped modulo pi."""
    n_win = round(period_s / (traj.t_s[1] - traj.t_s[0]))
    times, angles = [], []
    for k in range(0, len(traj.t_s) - n_win, n_win):
        tilt = np.array([rotation_matrix(q)[:2, 2] for q in traj.q[k : k + n_win : 4]])
        tilt -= tilt.mean(axis=0)
        axis = np.linalg.eigh(tilt.T @ tilt)[1][:, 1]
        angles.append(math.atan2(axis[1], axis[0]))
        times.append(traj.t_s[k + n_win // 2])
    return np.array(times), np.unwrap(2 * np.array(angles)) / 2


def test_pitch_swing_precesses_into_roll_while_yawing(params: VehicleParams) -> None:
    # Given a 10 degree pitch swing released while the blimp yaws at a held 0.5 rad/s
    r = 0.5
    hold_yaw = np.array([0.0, 0.0, 0.0, 0.0, 0.0, rotational_drag_eff_n_m_s(params)[2] * r])
    start = BlimpState.from_euler(pitch_rad=math.radians(10.0), w_rad_s=(0.0, 0.0, r))
    traj = simulate(BlimpModel(params), start, 20.0, DT_S, extra_body_wrench=hold_yaw)
    # Then the swing plane turns with the yaw at ~0.46 of its rate in inertial space (a
    # gyroscopic effect: neither fixed in inertial space nor carried along with the body) ...
    t, plane = _swing_plane_world_rad(traj, 1.0 / 0.70)
    ratio = np.polyfit(t, plane, 1)[0] / r
    assert 0.38 < ratio < 0.56
    # ... so in body axes the pitch swing has turned into roll.
    roll = np.abs(traj.euler_rad[:, 0])
    pitch0 = math.radians(10.0)
    assert roll[: round(0.5 / DT_S)].max() < 0.2 * pitch0
    assert roll.max() > 0.5 * pitch0
