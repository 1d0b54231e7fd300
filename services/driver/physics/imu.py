"""Simulated gondola IMU: biased noisy gyro, specific-force accelerometer, fused attitude."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from services.common.vehicle import VehicleParams
from services.driver.physics.kinematics import (
    quaternion_from_rotation_vector,
    quaternion_multiply,
    rotation_matrix,
)
from services.driver.physics.state import BlimpState

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class ImuReading:
    """One IMU sample in body FRD: gyro (rad/s), specific force (m/s^2), fused q (w, x, y, z)."""

    gyro_rad_s: Vec3
    accel_m_s2: Vec3
    attitude: Quat


def imu_position_m(params: VehicleParams) -> np.ndarray:
    """IMU location in body axes: on the gondola, r2 below the CB, so it swings with it."""
    return np.array([0.0, 0.0, params.r2_m])


def specific_force_m_s2(
    state: BlimpState, nu_dot: ArrayLike, point_body_m: ArrayLike, g_m_s2: float
) -> np.ndarray:
    """Specific force (body axes) at a body point: a_CB + w_dot x r + w x (w x r) - R^T g_world.

    a_CB = v_dot + w x v is the CB's inertial acceleration in body axes. Buoyancy is a real
    force, so at rest this reads (0, 0, -g).
    """
    nd = np.asarray(nu_dot, dtype=float)
    r = np.asarray(point_body_m, dtype=float)
    v, w = state.v_m_s, state.w_rad_s
    a_cb = nd[:3] + np.cross(w, v)
    a_point = a_cb + np.cross(nd[3:], r) + np.cross(w, np.cross(w, r))
    gravity_body = rotation_matrix(state.q).T @ np.array([0.0, 0.0, g_m_s2])
    return np.asarray(a_point - gravity_body)


class ImuModel:
    """Deterministic for a seed: biases are drawn once at construction, noise per sample.

    `sample` is meant to be called at params.imu_rate_hz; white-noise std per sample is the noise
    density times sqrt(rate). ideal=True gives the truth (no bias, no noise) for tests.
    """

    def __init__(self, params: VehicleParams | None = None, seed: int = 0, *,
                 ideal: bool = False) -> None:
        p = params if params is not None else VehicleParams()
        self.params = p
        self._rng = np.random.default_rng(seed)
        self._ideal = ideal
        self.position_m = imu_position_m(p)
        root_rate = math.sqrt(p.imu_rate_hz)
        self._gyro_std = 0.0 if ideal else p.gyro_noise_rad_s_sqrt_hz * root_rate
        self._accel_std = 0.0 if ideal else p.accel_noise_m_s2_sqrt_hz * root_rate
        self._att_std = 0.0 if ideal else p.attitude_noise_rad
        if ideal:
            self.gyro_bias_rad_s = np.zeros(3)
            self.accel_bias_m_s2 = np.zeros(3)
        else:
            self.gyro_bias_rad_s = self._rng.uniform(-p.gyro_bias_max_rad_s,
                                                     p.gyro_bias_max_rad_s, 3)
            self.accel_bias_m_s2 = self._rng.uniform(-p.accel_bias_max_m_s2,
                                                     p.accel_bias_max_m_s2, 3)

    def sample(self, state: BlimpState, nu_dot: ArrayLike) -> ImuReading:
        """Reading at `state`, given its body accelerations (BlimpModel.nu_dot(state))."""
        f = specific_force_m_s2(state, nu_dot, self.position_m, self.params.g_m_s2)
        gyro = np.asarray(state.w_rad_s) + self.gyro_bias_rad_s
        accel = f + self.accel_bias_m_s2
        q = np.asarray(state.q, dtype=float)
        if not self._ideal:
            # Draw order is fixed (gyro, accel, attitude) so a seed reproduces a whole log.
            gyro = gyro + self._gyro_std * self._rng.standard_normal(3)
            accel = accel + self._accel_std * self._rng.standard_normal(3)
            # Fused-attitude error as a small body-frame rotation, std attitude_noise per axis.
            err = quaternion_from_rotation_vector(self._att_std * self._rng.standard_normal(3))
            q = quaternion_multiply(q, err)
        q = q / np.linalg.norm(q)
        g0, g1, g2 = gyro.tolist()
        a0, a1, a2 = accel.tolist()
        qw, qx, qy, qz = q.tolist()
        return ImuReading((g0, g1, g2), (a0, a1, a2), (qw, qx, qy, qz))
