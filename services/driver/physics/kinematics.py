"""Quaternion, rotation-matrix and Euler-angle helpers (q = (w, x, y, z), body FRD to world NED)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def rotation_matrix(q: ArrayLike) -> np.ndarray:
    """(3, 3) body-to-world rotation of a quaternion; q need not be exactly unit length.

    The homogeneous form (every term quadratic, divided by |q|^2) gives a proper rotation for any
    non-zero q, so RK4 stages with slightly denormalised q still rotate without scaling.
    """
    w, x, y, z = (float(c) for c in np.asarray(q, dtype=float))
    s = 1.0 / (w * w + x * x + y * y + z * z)
    return np.array(
        [
            [(w * w + x * x - y * y - z * z) * s, 2 * (x * y - w * z) * s, 2 * (x * z + w * y) * s],
            [2 * (x * y + w * z) * s, (w * w - x * x + y * y - z * z) * s, 2 * (y * z - w * x) * s],
            [2 * (x * z - w * y) * s, 2 * (y * z + w * x) * s, (w * w - x * x - y * y + z * z) * s],
        ]
    )


def quaternion_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """(w, x, y, z) of the aerospace ZYX sequence: yaw, then pitch, then roll."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_from_quaternion(q: ArrayLike) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) in rad of q with shape (..., 4); result (..., 3)."""
    a = np.asarray(q, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    w, x, y, z = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    # Clip because rounding can push the argument a hair past +-1 at +-90 degrees pitch.
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quaternion_multiply(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Hamilton product a * b of (w, x, y, z) quaternions (rotation b first, then a)."""
    aw, ax, ay, az = np.asarray(a, dtype=float)
    bw, bx, by, bz = np.asarray(b, dtype=float)
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quaternion_from_rotation_vector(phi_rad: ArrayLike) -> np.ndarray:
    """Unit quaternion of a rotation by |phi| about phi / |phi| (small angles welcome)."""
    phi = np.asarray(phi_rad, dtype=float)
    angle = float(np.linalg.norm(phi))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * phi)]) / math.sqrt(1.0 + 0.25 * angle * angle)
    axis = phi / angle
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


def skew(a: ArrayLike) -> np.ndarray:
    """S(a) with S(a) b = a x b."""
    x, y, z = np.asarray(a, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
