"""The scene a synthetic pilot flies in: what a person watching the blimp perceives of it
(`PerceivedState`) and the ring it aims at (`TargetRing`), in world NED coordinates."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, field_validator

from schemas.common import Vec3
from schemas.truth import VehicleTruth

Vector = tuple[float, float, float]


def _sub(a: Vector, b: Vector) -> Vector:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Vector, b: Vector) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@dataclass(frozen=True, slots=True)
class PerceivedState:
    """What a person watching the blimp can see: where it is, how it moves, where it points."""

    position_ned_m: Vector
    velocity_ned_m_s: Vector
    yaw_rad: float
    yaw_rate_rad_s: float = 0.0

    @classmethod
    def from_truth(cls, truth: VehicleTruth) -> PerceivedState:
        """Extract the visible state from simulator ground truth (body velocity -> NED)."""
        w, x, y, z = truth.attitude
        u, v, wz = truth.velocity_body_m_s
        velocity = (
            (1 - 2 * (y * y + z * z)) * u + 2 * (x * y - w * z) * v + 2 * (x * z + w * y) * wz,
            2 * (x * y + w * z) * u + (1 - 2 * (x * x + z * z)) * v + 2 * (y * z - w * x) * wz,
            2 * (x * z - w * y) * u + 2 * (y * z + w * x) * v + (1 - 2 * (x * x + y * y)) * wz,
        )
        _, q, r = truth.rate_body_rad_s
        cos_pitch = math.cos(truth.pitch_rad)
        yaw_rate = (q * math.sin(truth.roll_rad) + r * math.cos(truth.roll_rad)) / (
            cos_pitch if abs(cos_pitch) > 1e-6 else 1e-6
        )
        return cls(
            position_ned_m=truth.position_m,
            velocity_ned_m_s=velocity,
            yaw_rad=truth.yaw_rad,
            yaw_rate_rad_s=yaw_rate,
        )


class TargetRing(BaseModel):
    """A ring to fly through: centre (world NED), radius, and the direction of passage."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    centre_ned_m: Vec3
    radius_m: float = Field(gt=0.0)
    normal_ned: Vec3 = Field(
        (1.0, 0.0, 0.0), description="Passage direction (normalised on load); through = along it."
    )

    @field_validator("normal_ned")
    @classmethod
    def _unit(cls, n: Vec3) -> Vec3:
        norm = math.sqrt(_dot(n, n))
        if norm < 1e-9:
            raise ValueError("ring normal must not be zero")
        return (n[0] / norm, n[1] / norm, n[2] / norm)

    def signed_distance_m(self, p_ned_m: Vector) -> float:
        """Distance of `p` past the ring's plane along the normal (< 0 on the approach side)."""
        return _dot(_sub(p_ned_m, self.centre_ned_m), self.normal_ned)

    def crossed(self, p0_ned_m: Vector, p1_ned_m: Vector) -> bool:
        """True if the segment p0 -> p1 passes through the ring in the passage direction."""
        s0, s1 = self.signed_distance_m(p0_ned_m), self.signed_distance_m(p1_ned_m)
        if not (s0 < 0.0 <= s1):
            return False
        f = -s0 / (s1 - s0)
        hit = tuple(a + (b - a) * f for a, b in zip(p0_ned_m, p1_ned_m, strict=True))
        offset = _sub((hit[0], hit[1], hit[2]), self.centre_ned_m)
        return _dot(offset, offset) <= self.radius_m**2
