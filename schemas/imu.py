"""Inertial measurements from the gondola IMU (hardware or simulated)."""

from __future__ import annotations

from pydantic import Field

from schemas.common import Frozen, Header, Quaternion, Vec3


class ImuSample(Frozen):
    """One IMU sample; `header.stamp_s` is the vehicle clock that times the controller."""

    header: Header
    gyro_rad_s: Vec3 = Field(description="Body rates (p, q, r) about FRD axes, rad/s.")
    accel_m_s2: Vec3 = Field(
        description="Specific force in body FRD, m/s^2; at rest it reads about (0, 0, -9.81)."
    )
    attitude: Quaternion | None = Field(
        None, description="Fused attitude (w, x, y, z) body to world NED, when the IMU provides it."
    )
