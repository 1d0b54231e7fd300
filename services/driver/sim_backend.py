"""The driver's sim backend: the SimPlant configured from the driver's config."""

from __future__ import annotations

from services.common.vehicle import VehicleParams, load_vehicle_params
from services.driver.config import DriverConfig
from services.driver.plant import PlantConfig, SimPlant


class SimBackend(SimPlant):
    """A `DriverBackend` (services.driver.backend): the plant never fails a sample, and its
    truth is the physics state."""

    has_truth = True
    sample_ok = True
    fault: str | None = None

    def __init__(self, config: DriverConfig) -> None:
        vehicle = (load_vehicle_params(config.vehicle_file) if config.vehicle_file
                   else VehicleParams())
        super().__init__(vehicle, PlantConfig(
            imu_rate_hz=config.imu_rate_hz, physics_rate_hz=config.physics_rate_hz,
            motor_latency_s=config.motor_latency_s, seed=config.seed,
            initial_pitch_rad=config.initial_pitch_rad,
            initial_yaw_rate_rad_s=config.initial_yaw_rate_rad_s,
        ))

    def counters(self) -> dict[str, int]:
        return {}  # nothing beyond the driver's own counters
