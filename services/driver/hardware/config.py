"""The `[hardware]` table of a vehicle file: I2C addresses, the motor channel map, the IMU mounting.

Pure (pydantic only). The physical parameters of the same file are VehicleParams; this table is
the wiring of one particular gondola, so a second blimp of the same type is one table away.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from services.common.vehicle import MOTOR_NAMES, N_MOTORS

AXES = ("x", "y", "z", "-x", "-y", "-z")


class HardwareConfigError(ValueError):
    """A bad [hardware] table; the message is one line for the CLI."""


class MotorChannel(BaseModel):
    """One ESC on the PWM board. The pulse for a normalised command u = direction * throttle is
    neutral + u (max - neutral) for u >= 0 and neutral + u (neutral - min) for u < 0, so a
    one-way ESC has neutral == min and a reversible one sits in the middle."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    channel: int = Field(ge=0, le=15, description="PCA9685 output 0-15.")
    direction: Literal[1, -1] = Field(1, description="-1: the propeller is mounted reversed.")
    pwm_min_us: float = Field(1000.0, ge=500, le=2500)
    pwm_neutral_us: float = Field(1000.0, ge=500, le=2500, description="Motor stopped.")
    pwm_max_us: float = Field(2000.0, ge=500, le=2500)

    @model_validator(mode="after")
    def _ordered(self) -> MotorChannel:
        if not self.pwm_min_us <= self.pwm_neutral_us < self.pwm_max_us:
            raise ValueError("need pwm_min_us <= pwm_neutral_us < pwm_max_us")
        return self


def _default_motors() -> tuple[MotorChannel, ...]:
    # Channels 0-5 in motor order; horizontal one-way ESCs 1000-2000 us stopped at 1000;
    # vertical reversible ESCs 1000-2000 us stopped at 1500.
    return tuple(MotorChannel(channel=i, pwm_neutral_us=1000.0 if i < 4 else 1500.0)
                 for i in range(N_MOTORS))


class HardwareConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    i2c_bus: int = Field(1, ge=0, le=255, description="/dev/i2c-N (1 on a Raspberry Pi).")
    bno055_address: int = Field(0x28, ge=0x08, le=0x77, description="0x28, or 0x29 with ADR high.")
    pca9685_address: int = Field(0x40, ge=0x08, le=0x77)
    pwm_frequency_hz: float = Field(50.0, ge=24, le=400, description="ESC frame rate.")
    imu_fusion_mode: Literal["imuplus", "ndof"] = Field(
        "imuplus", description="imuplus: gyro + accelerometer, relative heading (indoors the "
        "magnetometer is disturbed by steel and the motors); ndof adds the magnetometer.")
    imu_axes: tuple[str, str, str] = Field(
        ("x", "-y", "-z"), description="Body FRD x, y, z as signed BNO055 axes: the chip's "
        "x forward, dot up gives x, -y, -z.")
    motors: tuple[MotorChannel, ...] = Field(
        default_factory=_default_motors, description="In motor order: " + ", ".join(MOTOR_NAMES))
    i2c_retry_s: float = Field(0.5, gt=0, le=10, description="After an I2C error, retry in.")

    @model_validator(mode="after")
    def _check(self) -> HardwareConfig:
        if len(self.motors) != N_MOTORS:
            raise ValueError(f"motors: need {N_MOTORS} channels, got {len(self.motors)}")
        channels = [m.channel for m in self.motors]
        if len(set(channels)) != len(channels):
            raise ValueError(f"motors: channel used twice in {channels}")
        if any(a not in AXES for a in self.imu_axes):
            raise ValueError(f"imu_axes: each of {', '.join(AXES)}")
        if sorted(a[-1] for a in self.imu_axes) != ["x", "y", "z"]:
            raise ValueError(f"imu_axes {self.imu_axes}: each sensor axis exactly once")
        from services.driver.hardware.mounting import mounting_matrix

        if round(float(np.linalg.det(mounting_matrix(self.imu_axes)))) != 1:
            raise ValueError(f"imu_axes {self.imu_axes}: a mirror image, not a rotation")
        if self.bno055_address == self.pca9685_address:
            raise ValueError("bno055_address and pca9685_address are the same")
        return self


def load_hardware_config(path: str | Path | None) -> HardwareConfig:
    """The [hardware] table of a vehicle file (defaults if there is none or no file)."""
    if path is None:
        return HardwareConfig()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text()).get("hardware", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise HardwareConfigError(f"{path}: cannot read: {exc}") from exc
    try:
        return HardwareConfig.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "(table)"
        message = first["msg"].removeprefix("Value error, ")
        raise HardwareConfigError(f"{path}: hardware.{loc}: {message}") from exc
