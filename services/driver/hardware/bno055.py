"""Bosch BNO055 9-axis IMU with on-chip fusion, over I2C (register map: datasheet BST-BNO055-DS000,
section 4). Only page 0 registers are used.

Set-up: CONFIG mode, units (m/s^2, rad/s, quaternion), then the fusion mode (IMUPLUS by
default: gyro + accelerometer, no magnetometer). Reads: one 6-byte block each for the gyro and
the accelerometer and 8 bytes for the quaternion, little-endian signed 16-bit; plus CALIB_STAT.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from services.driver.hardware.i2c import I2CBus

CHIP_ID_VALUE = 0xA0
# Page 0 registers
CHIP_ID = 0x00
PAGE_ID = 0x07
ACC_DATA_X_LSB = 0x08
GYR_DATA_X_LSB = 0x14
QUA_DATA_W_LSB = 0x20
CALIB_STAT = 0x35
ST_RESULT = 0x36
SYS_STATUS = 0x39
SYS_ERR = 0x3A
UNIT_SEL = 0x3B
OPR_MODE = 0x3D
PWR_MODE = 0x3E
SYS_TRIGGER = 0x3F
# OPR_MODE values (datasheet table 3-5)
MODE_CONFIG = 0x00
MODE_IMUPLUS = 0x08
MODE_NDOF = 0x0C
FUSION_MODES = {"imuplus": MODE_IMUPLUS, "ndof": MODE_NDOF}
# UNIT_SEL: accel m/s^2 (bit0 = 0), gyro rad/s (bit1 = 1), Euler rad (bit2 = 1), degC,
# Windows orientation (bit7 = 0)
UNIT_SEL_SI = 0b0000_0110
# Scales (datasheet tables 3-17, 3-22, 3-31)
ACCEL_LSB_PER_M_S2 = 100.0
GYRO_LSB_PER_RAD_S = 900.0
QUAT_LSB = float(1 << 14)
# Mode switch times (datasheet table 3-6): to CONFIG 19 ms, from CONFIG 7 ms
CONFIG_SWITCH_S = 0.025
FUSION_SWITCH_S = 0.010


@dataclass(frozen=True)
class Calibration:
    """CALIB_STAT: 0 (uncalibrated) to 3 (fully calibrated) per part."""

    system: int
    gyro: int
    accel: int
    mag: int

    @classmethod
    def from_register(cls, value: int) -> Calibration:
        return cls((value >> 6) & 3, (value >> 4) & 3, (value >> 2) & 3, value & 3)


@dataclass(frozen=True)
class Bno055Reading:
    """In the BNO055's own axes; the quaternion is sensor-to-world (w, x, y, z)."""

    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    quaternion: np.ndarray
    calibration: Calibration


def _int16(lsb: int, msb: int) -> int:
    value = lsb | (msb << 8)
    return value - 0x10000 if value & 0x8000 else value


def _vector(raw: list[int], count: int) -> np.ndarray:
    return np.array([_int16(raw[2 * i], raw[2 * i + 1]) for i in range(count)], dtype=float)


class Bno055:
    def __init__(self, bus: I2CBus, address: int = 0x28,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.bus = bus
        self.address = address
        self._sleep = sleep

    def chip_id(self) -> int:
        return self.bus.read_byte_data(self.address, CHIP_ID)

    def configure(self, fusion_mode: str = "imuplus") -> None:
        """CONFIG mode, SI units, then the fusion mode. Raises OSError on a bus error."""
        if (chip := self.chip_id()) != CHIP_ID_VALUE:
            raise OSError(f"BNO055 at 0x{self.address:02x}: chip id 0x{chip:02x}, expected 0xa0")
        self.bus.write_byte_data(self.address, PAGE_ID, 0)
        self.bus.write_byte_data(self.address, OPR_MODE, MODE_CONFIG)
        self._sleep(CONFIG_SWITCH_S)
        self.bus.write_byte_data(self.address, UNIT_SEL, UNIT_SEL_SI)
        self.bus.write_byte_data(self.address, OPR_MODE, FUSION_MODES[fusion_mode])
        self._sleep(FUSION_SWITCH_S)

    def read(self) -> Bno055Reading:
        accel = _vector(self.bus.read_i2c_block_data(self.address, ACC_DATA_X_LSB, 6), 3)
        gyro = _vector(self.bus.read_i2c_block_data(self.address, GYR_DATA_X_LSB, 6), 3)
        quat = _vector(self.bus.read_i2c_block_data(self.address, QUA_DATA_W_LSB, 8), 4)
        calib = self.bus.read_byte_data(self.address, CALIB_STAT)
        q = quat / QUAT_LSB
        norm = float(np.linalg.norm(q))
        if not 0.9 < norm < 1.1:  # all zeros before fusion starts, or a torn read
            raise OSError(f"BNO055: quaternion norm {norm:.3f}, fusion not running")
        return Bno055Reading(gyro / GYRO_LSB_PER_RAD_S, accel / ACCEL_LSB_PER_M_S2, q / norm,
                             Calibration.from_register(calib))

    def status(self) -> tuple[int, int]:
        """(SYS_STATUS, SYS_ERR)."""
        return (self.bus.read_byte_data(self.address, SYS_STATUS),
                self.bus.read_byte_data(self.address, SYS_ERR))
