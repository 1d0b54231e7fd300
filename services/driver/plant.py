"""The simulated vehicle as the driver sees it: physics, IMU, motor latency; one IMU period a step.

Pure (explicit time, no transport): the driver's sim backend and the in-process experiment run the
same plant, so in-process and Zenoh lockstep flights agree sample for sample.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from services.common.vehicle import VehicleParams
from services.driver.physics.disturbances import DisturbanceParams
from services.driver.physics.imu import ImuModel, ImuReading
from services.driver.physics.kinematics import quaternion_from_euler
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState

NEUTRAL = (0.0,) * 6


@dataclass(frozen=True)
class PlantConfig:
    imu_rate_hz: float = 100.0
    physics_rate_hz: float = 200.0
    motor_latency_s: float = 0.0
    seed: int = 0
    initial_position_m: tuple[float, float, float] = (0.0, 0.0, -1.5)
    initial_yaw_rad: float = 0.0
    initial_pitch_rad: float = 0.0
    initial_yaw_rate_rad_s: float = 0.0
    ideal_imu: bool = False
    """An IMU without noise or bias (tests that isolate a law from the sensor); the driver's is
    never ideal."""


class SimPlant:
    """Advance with `apply(command)` then `advance()`; read `imu_reading()` and `truth()`."""

    def __init__(
        self,
        vehicle: VehicleParams,
        config: PlantConfig,
        disturbances: DisturbanceParams | None = None,
        initial_state: BlimpState | None = None,
    ) -> None:
        """`initial_state` replaces the config's initial position, pitch, yaw and yaw rate (a
        test that starts the vehicle swinging or turning)."""
        self.vehicle = vehicle
        self.config = config
        self.model = BlimpModel(vehicle, disturbances, seed=config.seed)
        self.imu = ImuModel(vehicle, seed=config.seed + 1, ideal=config.ideal_imu)
        self.imu_period_s = 1.0 / config.imu_rate_hz
        self.substeps = max(1, math.ceil(config.physics_rate_hz / config.imu_rate_hz))
        self.dt_s = self.imu_period_s / self.substeps
        q = quaternion_from_euler(0.0, config.initial_pitch_rad, config.initial_yaw_rad)
        self.state = initial_state if initial_state is not None else BlimpState.make(
            p_m=config.initial_position_m, q=q, w_rad_s=(0.0, 0.0, config.initial_yaw_rate_rad_s)
        )
        self.step_index = 0
        self._pending: deque[tuple[float, tuple[float, ...]]] = deque()
        self._active: tuple[float, ...] = NEUTRAL
        self._reading: ImuReading = self.imu.sample(self.state, self.model.nu_dot(self.state))

    @property
    def time_s(self) -> float:
        # Integer step count times the period: no drift from summing floats.
        return self.step_index * self.imu_period_s

    def apply(self, throttle_norm: np.ndarray | tuple[float, ...]) -> None:
        """Command the motors now; it takes effect after the configured latency."""
        command = tuple(float(c) for c in throttle_norm)
        if self.config.motor_latency_s <= 0.0:
            self._pending.clear()
            self._active = command
        else:
            self._pending.append((self.time_s + self.config.motor_latency_s, command))

    def neutral(self) -> None:
        self._pending.clear()
        self._active = NEUTRAL

    def advance(self) -> None:
        """Integrate one IMU period and take the IMU sample at its end."""
        t0 = self.time_s
        for k in range(self.substeps):
            t = t0 + k * self.dt_s
            while self._pending and self._pending[0][0] <= t + 1e-12:
                self._active = self._pending.popleft()[1]
            self.state = self.model.step(self.state, self._active, self.dt_s)
        self.step_index += 1
        self._reading = self.imu.sample(self.state, self.model.nu_dot(self.state))

    def imu_reading(self) -> ImuReading:
        return self._reading

    def truth(self) -> dict[str, object]:
        """VehicleTruth fields (without header) of the current state."""
        s = self.state
        roll, pitch, yaw = s.euler_rad
        return {
            "position_m": tuple(s.p_m.tolist()),
            "attitude": tuple(s.q.tolist()),
            "velocity_body_m_s": tuple(s.v_m_s.tolist()),
            "rate_body_rad_s": tuple(s.w_rad_s.tolist()),
            "roll_rad": float(roll),
            "pitch_rad": float(pitch),
            "yaw_rad": float(yaw),
            "thrust_n": tuple(s.thrust_n.tolist()),
        }
