"""IMU model: specific force at the gondola, seeded noise and biases, fused attitude."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DT_S

from lab.physics.scenarios import free_swing
from services.common.vehicle import VehicleParams
from services.driver.physics.imu import ImuModel, specific_force_m_s2
from services.driver.physics.kinematics import quaternion_multiply
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState


def test_at_rest_tilted_accelerometer_sees_gravity_in_body_axes(params: VehicleParams) -> None:
    # Held at a pitch (zero rates and accelerations) the reading is -R^T g_world.
    theta = math.radians(20.0)
    s = BlimpState.from_euler(pitch_rad=theta)
    f = specific_force_m_s2(s, np.zeros(6), (0.0, 0.0, params.r2_m), params.g_m_s2)
    g = params.g_m_s2
    assert f == pytest.approx((g * math.sin(theta), 0.0, -g * math.cos(theta)), abs=1e-12)


def test_centripetal_term_at_the_imu_lever_arm(params: VehicleParams) -> None:
    # Spinning about z at r, a point on the z axis has no centripetal acceleration; a roll rate
    # p gives -p^2 r2 along z... w x (w x r) with w = (p, 0, 0), r = (0, 0, r2) is (0, 0, -p^2 r2).
    p_rate = 2.0
    s = BlimpState.make(w_rad_s=(p_rate, 0.0, 0.0))
    f = specific_force_m_s2(s, np.zeros(6), (0.0, 0.0, params.r2_m), params.g_m_s2)
    assert f == pytest.approx((0.0, 0.0, -p_rate**2 * params.r2_m - params.g_m_s2), abs=1e-12)


def test_swing_corrupts_an_accelerometer_tilt_estimate(params: VehicleParams) -> None:
    # The sim must show why the controller cannot level on the accelerometer alone.
    model = BlimpModel(params)
    imu = ImuModel(params, ideal=True)
    traj = free_swing(model, math.radians(10.0), duration_s=3.0, dt_s=DT_S)
    from_accel, truth = [], []
    for k in range(0, len(traj.t_s), 5):
        s = traj.state(k)
        f = imu.sample(s, model.nu_dot(s)).accel_m_s2
        from_accel.append(math.atan2(f[0], -f[2]))
        truth.append(s.euler_rad[1])
    # The gondola's own swing acceleration hides a third of the tilt or more.
    assert np.abs(np.subtract(from_accel, truth)).max() > math.radians(3.0)
    assert np.abs(from_accel).max() < 0.8 * np.abs(truth).max()


def test_imu_is_deterministic_for_a_seed(params: VehicleParams) -> None:
    model = BlimpModel(params)
    s = BlimpState.from_euler(0.05, 0.1, 0.2, w_rad_s=(0.1, 0.0, 0.3))
    nu_dot = model.nu_dot(s)

    def readings(seed: int) -> list[tuple[float, ...]]:
        imu = ImuModel(params, seed)
        return [sum((r.gyro_rad_s, r.accel_m_s2, r.attitude), ()) for r in
                (imu.sample(s, nu_dot) for _ in range(50))]

    assert readings(3) == readings(3)
    assert readings(3) != readings(4)


def test_noise_and_bias_have_the_configured_size(params: VehicleParams) -> None:
    s = BlimpState.make()
    imu = ImuModel(params, seed=1)
    samples = [imu.sample(s, np.zeros(6)) for _ in range(4000)]
    gyro = np.array([r.gyro_rad_s for r in samples])
    accel = np.array([r.accel_m_s2 for r in samples])
    assert np.all(np.abs(imu.gyro_bias_rad_s) <= params.gyro_bias_max_rad_s)
    assert np.all(np.abs(imu.accel_bias_m_s2) <= params.accel_bias_max_m_s2)
    rate_root = math.sqrt(params.imu_rate_hz)
    assert gyro.mean(axis=0) == pytest.approx(imu.gyro_bias_rad_s, abs=3e-4)
    assert gyro.std(axis=0) == pytest.approx([params.gyro_noise_rad_s_sqrt_hz * rate_root] * 3,
                                             rel=0.1)
    assert accel.std(axis=0) == pytest.approx([params.accel_noise_m_s2_sqrt_hz * rate_root] * 3,
                                              rel=0.1)
    # Fused attitude: about 1 degree of error per axis, unit quaternion.
    errors = []
    for r in samples[:1000]:
        q_err = quaternion_multiply(np.array([1.0, 0.0, 0.0, 0.0]), np.array(r.attitude))
        assert np.linalg.norm(q_err) == pytest.approx(1.0, abs=1e-12)
        errors.append(2.0 * q_err[1:] * np.sign(q_err[0]))
    assert np.std(errors, axis=0) == pytest.approx([params.attitude_noise_rad] * 3, rel=0.15)


def test_ideal_imu_reads_truth(params: VehicleParams) -> None:
    s = BlimpState.from_euler(0.1, 0.0, 0.0, w_rad_s=(0.1, 0.2, 0.3))
    r = ImuModel(params, ideal=True).sample(s, np.zeros(6))
    assert r.gyro_rad_s == pytest.approx(tuple(s.w_rad_s), abs=1e-15)
    assert r.attitude == pytest.approx(tuple(s.q), abs=1e-15)
