"""Pitch and roll for the controller: the IMU's fused attitude when present, else a tilt filter.

Without a fused attitude the accelerometer's tilt (specific force at rest is (0, 0, -g)) is
corrupted by the swing and by acceleration, since the IMU hangs r2 below the CB; a complementary
filter integrates the gyro and leans on the accelerometer with time constant tau, which rejects
the 0.7 Hz swing's fake tilt while keeping the gyro from drifting. The fused attitude (BNO055
style, ~1 degree noise per sample) goes through the same filter with a shorter time constant.
"""

from __future__ import annotations

import math

from schemas.imu import ImuSample


def euler_from_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad, ZYX convention, from (w, x, y, z) body FRD to world NED."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def tilt_from_accel(accel_m_s2: tuple[float, float, float]) -> tuple[float, float]:
    """(roll, pitch) in rad from the specific force; nose up reads +x, right side down reads -y."""
    ax, ay, az = accel_m_s2
    roll = math.atan2(-ay, -az)
    pitch = math.atan2(ax, math.sqrt(ay * ay + az * az))
    return roll, pitch


class AttitudeEstimator:
    """Keeps (roll, pitch) from a stream of IMU samples, with explicit dt.

    Both sources go through the same complementary filter: propagate with the gyro, pull toward
    the measurement (fused attitude, else accelerometer tilt) with its own time constant. With a
    short constant on the fused attitude this removes most of its ~1 degree sample noise at no
    lag (the gyro carries the fast part); a time constant of 0 uses the measurement raw.
    """

    __slots__ = ("fused_time_constant_s", "accel_time_constant_s", "_roll", "_pitch", "_source")

    def __init__(
        self, fused_time_constant_s: float = 0.2, accel_time_constant_s: float = 1.0
    ) -> None:
        self.fused_time_constant_s = fused_time_constant_s
        self.accel_time_constant_s = accel_time_constant_s
        self._roll = 0.0
        self._pitch = 0.0
        self._source = 0
        """0: not initialised, 1: fused attitude, 2: accelerometer (a source change re-seeds)."""

    def reset(self) -> None:
        self._source = 0

    def update(self, imu: ImuSample, dt_s: float) -> tuple[float, float]:
        """(roll, pitch) in rad at this sample."""
        if imu.attitude is not None:
            roll_m, pitch_m, _ = euler_from_quaternion(imu.attitude)
            tau, source = self.fused_time_constant_s, 1
        else:
            roll_m, pitch_m = tilt_from_accel(imu.accel_m_s2)
            tau, source = self.accel_time_constant_s, 2
        if self._source != source or tau <= 0.0:
            self._roll, self._pitch, self._source = roll_m, pitch_m, source
            return roll_m, pitch_m
        if dt_s > 0.0:
            p, q, r = imu.gyro_rad_s
            sr, cr = math.sin(self._roll), math.cos(self._roll)
            tp = math.tan(self._pitch)
            # Euler-angle rates from body rates (ZYX).
            roll = self._roll + (p + (q * sr + r * cr) * tp) * dt_s
            pitch = self._pitch + (q * cr - r * sr) * dt_s
            k = dt_s / (tau + dt_s)
            self._roll = roll + k * (roll_m - roll)
            self._pitch = pitch + k * (pitch_m - pitch)
        return self._roll, self._pitch
