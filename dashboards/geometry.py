"""Static 3D geometry: the world frame, each blimp's envelope, gondola and thrusters, rings.

Frames: world NED (logged as `ViewCoordinates.FRD` at the root: x north, y east, z down), body
FRD. The geometry comes from the vehicle file (`VehicleParams`), so `--vehicle-file` reaches the
3D view.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import rerun as rr

from dashboards.colours import AXIS_COLORS, MOTOR_COLORS, VEHICLE_COLORS, rgba
from dashboards.paths import body_path, ring_path
from services.common.vehicle import MOTOR_NAMES, VehicleParams, thruster_positions_m

LogStatic = Callable[[str, Any], None]
"""`log_static(entity, archetype)`: one static row to every sink."""


def log_world(log_static: LogStatic) -> None:
    log_static("/", rr.ViewCoordinates.FRD)  # world NED: x north, y east, z down


def log_vehicle(log_static: LogStatic, vehicle_id: str, index: int, p: VehicleParams) -> None:
    """The blimp's body geometry, static, under its body frame."""
    color = VEHICLE_COLORS[index % len(VEHICLE_COLORS)]
    body = body_path(vehicle_id)
    log_static(f"{body}/envelope", rr.Ellipsoids3D(
        half_sizes=[[p.envelope_diameter_m / 2, p.envelope_diameter_m / 2,
                     p.envelope_height_m / 2]],
        colors=rgba([(color & 0xFFFFFF00) | 0x60]), fill_mode="solid", labels=[vehicle_id],
        show_labels=True))
    half_gondola = p.gondola_height_m / 2
    log_static(f"{body}/gondola", rr.Boxes3D(
        centers=[[0.0, 0.0, p.r2_m - half_gondola]],
        half_sizes=[[p.r3_m + 0.01, p.r3_m + 0.01, half_gondola]],
        colors=rgba([0x5D4037FF]), fill_mode="solid"))
    log_static(f"{body}/thrusters", rr.Points3D(
        thruster_positions_m(p), colors=rgba(MOTOR_COLORS), radii=[0.008],
        labels=list(MOTOR_NAMES), show_labels=False))
    axis = p.envelope_diameter_m * 0.6
    log_static(f"{body}/axes", rr.Arrows3D(
        vectors=[[axis, 0, 0], [0, axis, 0], [0, 0, axis]], colors=rgba(AXIS_COLORS),
        labels=["forward", "right", "down"], show_labels=False, radii=[0.004]))


def ring_points(center_ned_m: Sequence[float], radius_m: float, normal_ned: Sequence[float],
                segments: int = 64) -> np.ndarray:
    """Points of a circle of `radius_m` about `center_ned_m`, in the plane normal to the normal."""
    n = np.asarray(normal_ned, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    angles = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    return (np.asarray(center_ned_m, dtype=float)[None, :]
            + radius_m * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v))


def log_ring(rec: rr.RecordingStream, center_ned_m: Sequence[float], radius_m: float, *,
             normal_ned: Sequence[float] = (1.0, 0.0, 0.0), name: str = "target",
             color: int = 0xFFD600FF, segments: int = 64) -> str:
    """Log a world-fixed target ring (static) at `world/rings/<name>`; returns the entity path.

    `normal_ned` is the direction the ring is flown through (default: north).
    """
    path = ring_path(name)
    rec.log(path, rr.LineStrips3D([ring_points(center_ned_m, radius_m, normal_ned, segments)],
                                  colors=rgba([color]), radii=[0.02], labels=[name]),
            static=True)
    return path
