"""Configuration of the driver service (sim or hardware backend)."""

from __future__ import annotations

from dataclasses import replace
from enum import StrEnum
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from schemas.common import VehicleId
from services.common.timeouts import DOCUMENTED, IMU_RATE_HZ, Timeouts, check_order


class ClockMode(StrEnum):
    REALTIME = "realtime"  # what a human flies: one IMU period per wall-clock period
    LOCKSTEP = "lockstep"  # advance only after the controller answered the previous sample


class DriverConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    vehicle_id: VehicleId = "blimp1"
    backend: str = Field("sim", pattern=r"^(sim|hardware)$")
    clock: ClockMode = ClockMode.REALTIME
    imu_rate_hz: float = Field(IMU_RATE_HZ, ge=10, le=1000)
    physics_rate_hz: float = Field(200.0, ge=100, le=5000, description="RK4 step rate.")
    motor_latency_s: float = Field(0.0, ge=0, le=0.5, description="Sim: command to motor delay.")
    motor_timeout_s: float = Field(
        DOCUMENTED.motor_timeout_s, gt=0, le=5,
        description="No motor command for this long: motors neutral. Ordered with the "
        "controller's timeouts (services.common.timeouts).",
    )
    lockstep_timeout_s: float = Field(
        0.5, gt=0, le=30, description="Lockstep: re-publish the sample after this wait."
    )
    lockstep_give_up_s: float = Field(
        20.0, gt=0, le=600, description="Lockstep: give up after waiting this long in total."
    )
    wait_for: tuple[str, ...] = Field(
        (), description="Services whose heartbeat must be seen before the first sample (sim)."
    )
    wait_for_timeout_s: float = Field(60.0, gt=0, le=600)
    duration_s: float | None = Field(None, gt=0, description="Stop after this much vehicle time.")
    seed: int = 0
    vehicle_file: Path | None = Field(
        None, description="TOML vehicle parameters (deploy/vehicles)."
    )
    publish_truth: bool = True
    fused_attitude: bool = True
    initial_yaw_rate_rad_s: float = Field(0.0, ge=-5, le=5, description="Sim: initial spin.")
    initial_pitch_rad: float = Field(0.0, ge=-1, le=1, description="Sim: initial pitch.")

    def timeouts(self) -> Timeouts:
        """This driver's timeouts beside the controller's documented ones."""
        return replace(DOCUMENTED, imu_period_s=1.0 / self.imu_rate_hz,
                       motor_timeout_s=self.motor_timeout_s)

    @model_validator(mode="after")
    def _timeouts_in_order(self) -> DriverConfig:
        if self.clock is ClockMode.REALTIME:  # lockstep has no motor timeout
            check_order(self.timeouts())
        return self
