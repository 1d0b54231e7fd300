"""Pure blimp physics for the simulator: 6-DOF model, IMU and disturbances."""

from services.driver.physics.disturbances import DisturbanceParams, DisturbanceProcess
from services.driver.physics.imu import ImuModel, ImuReading, specific_force_m_s2
from services.driver.physics.kinematics import (
    euler_from_quaternion,
    quaternion_from_euler,
    rotation_matrix,
)
from services.driver.physics.model import (
    BlimpModel,
    mass_matrix,
    wrench_at_point,
)
from services.driver.physics.state import (
    STATE_SIZE,
    BlimpState,
)

__all__ = [
    "STATE_SIZE",
    "BlimpModel",
    "BlimpState",
    "DisturbanceParams",
    "DisturbanceProcess",
    "ImuModel",
    "ImuReading",
    "euler_from_quaternion",
    "mass_matrix",
    "quaternion_from_euler",
    "rotation_matrix",
    "specific_force_m_s2",
    "wrench_at_point",
]
