"""The scene a synthetic pilot flies in: what a person watching the blimp perceives of it
(`PerceivedState`) and the ring it aims at (`TargetRing`, the product's
services/pilot/ring.py), in world NED coordinates."""

from __future__ import annotations

import math
from dataclasses import dataclass

from schemas.truth import VehicleTruth
from services.pilot.ring import TargetRing, Vector

__all__ = ["PerceivedState", "TargetRing", "Vector"]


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
