"""Attitude conversions between our (w, x, y, z) quaternions, Euler angles and Rerun's (x, y, z, w).

Pure (no rerun import), so service code and tests can use it. Our quaternions rotate body FRD
into world NED; angles are ZYX aerospace (yaw about down, pitch nose-up positive, roll right-wing
down positive).
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def quat_wxyz_to_xyzw(q: Sequence[float]) -> tuple[float, float, float, float]:
    """Our (w, x, y, z) to Rerun's (x, y, z, w); the rotation is unchanged."""
    w, x, y, z = q
    return (x, y, z, w)


def euler_from_quat(q: Sequence[float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw), rad, of a (w, x, y, z) body FRD -> world NED quaternion."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of ZYX aerospace angles, rad (the inverse of euler_from_quat)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
