"""Simulator ground truth: the state the physics integrates, for telemetry and tests only."""

from __future__ import annotations

from pydantic import Field

from schemas.common import Finite, Frozen, Header, Quaternion, Vec3


class VehicleTruth(Frozen):
    """True state of the simulated blimp at `header.stamp_s` (sim time)."""

    header: Header
    position_m: Vec3 = Field(description="Centre of buoyancy in world NED, m.")
    attitude: Quaternion = Field(description="(w, x, y, z) body FRD to world NED.")
    velocity_body_m_s: Vec3 = Field(description="CB velocity in body axes, m/s.")
    rate_body_rad_s: Vec3 = Field(description="Body rates (p, q, r), rad/s.")
    roll_rad: Finite
    pitch_rad: Finite
    yaw_rad: Finite
    thrust_n: tuple[Finite, Finite, Finite, Finite, Finite, Finite] = Field(
        description="Actual thrust of each motor after lag and saturation, N."
    )
