"""A ring to fly through (world NED): the pilot's target, drawn by telemetry in the 3D scene.

Pure geometry: where its plane is and whether a segment of a flight passes through it.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field, field_validator

from schemas.common import Vec3

Vector = tuple[float, float, float]


def _sub(a: Vector, b: Vector) -> Vector:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Vector, b: Vector) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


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
