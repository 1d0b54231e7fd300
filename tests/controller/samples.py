"""The IMU sample the controller tests feed it: a time stamp, body rates and a pitch attitude."""

from __future__ import annotations

import math

from schemas.common import Header
from schemas.imu import ImuSample


def imu(t: float, gyro=(0.0, 0.0, 0.0), pitch_rad: float = 0.0) -> ImuSample:
    """A level-but-for-pitch sample at stamp `t` (s), gravity only on the accelerometer."""
    q = (math.cos(pitch_rad / 2), 0.0, math.sin(pitch_rad / 2), 0.0)
    return ImuSample(
        header=Header(source="driver", seq=0, stamp_s=t),
        gyro_rad_s=gyro,
        accel_m_s2=(0.0, 0.0, -9.81),
        attitude=q,
    )
