"""The IMU's mounting: BNO055 sensor axes to body FRD, and its fused frame to world NED. Pure.

The BNO055 reports in its own right-handed axes (datasheet section 3.4, the dot marks the +x/+y
corner, z out of the top face) and, fused, the sensor's attitude relative to an east-north-up
world (x east, y north, z up; in IMUPLUS mode "north" is the heading at power-on). The project
uses body FRD and world NED (services/driver/physics/kinematics.py).
"""

from __future__ import annotations

import numpy as np

# world NED from world ENU: n = y_enu, e = x_enu, d = -z_enu
NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def mounting_matrix(imu_axes: tuple[str, str, str]) -> np.ndarray:
    """A with v_body = A v_sensor, from the body axes named as signed sensor axes."""
    a = np.zeros((3, 3))
    for row, name in enumerate(imu_axes):
        sign = -1.0 if name.startswith("-") else 1.0
        a[row, "xyz".index(name[-1])] = sign
    return a


def quaternion_from_matrix(r: np.ndarray) -> np.ndarray:
    """(w, x, y, z), w >= 0, of a proper rotation matrix (Shepperd's method, stable)."""
    t = float(np.trace(r))
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                      (r[1, 0] - r[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = np.empty(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


class Mounting:
    """Convert one BNO055 reading to body FRD / world NED."""

    def __init__(self, imu_axes: tuple[str, str, str]) -> None:
        self.body_from_sensor = mounting_matrix(imu_axes)

    def vector(self, v_sensor: np.ndarray) -> np.ndarray:
        return self.body_from_sensor @ np.asarray(v_sensor, dtype=float)

    def attitude(self, q_enu_from_sensor: np.ndarray) -> np.ndarray:
        """Body-to-NED quaternion from the sensor-to-ENU quaternion (w, x, y, z)."""
        from services.driver.physics.kinematics import rotation_matrix

        r_enu_sensor = rotation_matrix(q_enu_from_sensor)
        r_ned_body = NED_FROM_ENU @ r_enu_sensor @ self.body_from_sensor.T
        return quaternion_from_matrix(r_ned_body)

    def sensor_attitude(self, q_ned_from_body: np.ndarray) -> np.ndarray:
        """The inverse of `attitude` (what the sensor reports for a body attitude): emulation."""
        from services.driver.physics.kinematics import rotation_matrix

        r_ned_body = rotation_matrix(q_ned_from_body)
        return quaternion_from_matrix(NED_FROM_ENU.T @ r_ned_body @ self.body_from_sensor)
