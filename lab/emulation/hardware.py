"""EMULATION of the I2C devices, for tests and bench runs without the gondola: a bus with a
BNO055 and a PCA9685 modelled from their datasheets' register maps (the parts the driver uses,
with the behaviours that catch driver mistakes: units by UNIT_SEL, no fusion output in CONFIG
mode, PRE_SCALE writable only asleep, auto-increment only with MODE1.AI), fault injection, and
an optional coupling to the simulated blimp (the PWM outputs drive it, the BNO055 reads it).
Nothing here talks to real hardware.
"""

from __future__ import annotations

import errno
import threading
from collections.abc import Callable

import numpy as np

from services.driver.hardware import bno055 as B
from services.driver.hardware import pca9685 as P
from services.driver.hardware.config import HardwareConfig
from services.driver.hardware.mounting import Mounting
from services.driver.hardware.pwm import pulse_from_counts, throttle_from_pulse


class EmulatedDevice:
    def __init__(self) -> None:
        self.regs = bytearray(256)

    def read(self, register: int, length: int) -> list[int]:
        return [self.regs[(register + i) & 0xFF] for i in range(length)]

    def write(self, register: int, data: list[int]) -> None:
        for i, value in enumerate(data):
            self.regs[(register + i) & 0xFF] = value & 0xFF


class EmulatedBno055(EmulatedDevice):
    """`motion()` gives (gyro rad/s, specific force m/s^2, sensor-to-ENU quaternion) in the
    sensor's axes; the registers are filled from it on each read, in the units UNIT_SEL asks."""

    def __init__(self, motion: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        super().__init__()
        self.motion = motion
        self.regs[B.CHIP_ID] = B.CHIP_ID_VALUE
        self.regs[0x01], self.regs[0x02], self.regs[0x03] = 0xFB, 0x32, 0x0F  # ACC/MAG/GYR ids
        self.regs[B.OPR_MODE] = B.MODE_CONFIG
        self.regs[B.UNIT_SEL] = 0x80  # power-on: Android orientation, m/s^2, dps, degrees
        self.regs[B.ST_RESULT] = 0x0F
        self.calibration = B.Calibration(0, 0, 0, 0)
        self._sample: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def write(self, register: int, data: list[int]) -> None:
        for i, value in enumerate(data):
            reg = register + i
            if reg == B.UNIT_SEL and self.regs[B.OPR_MODE] != B.MODE_CONFIG:
                continue  # writable in CONFIG mode only (datasheet 3.3)
            if reg == B.CHIP_ID:
                continue  # read-only
            self.regs[reg] = value & 0xFF
        self.regs[B.SYS_STATUS] = 5 if self.regs[B.OPR_MODE] != B.MODE_CONFIG else 0

    def read(self, register: int, length: int) -> list[int]:
        # A new sample when the accelerometer block is read (the driver's first read of each
        # sample); the gyro, quaternion and status reads that follow see the same sample.
        self._fill(new_sample=register == B.ACC_DATA_X_LSB or self._sample is None)
        return super().read(register, length)

    def _fill(self, new_sample: bool) -> None:
        c = self.calibration
        self.regs[B.CALIB_STAT] = (c.system << 6) | (c.gyro << 4) | (c.accel << 2) | c.mag
        if self.regs[B.OPR_MODE] == B.MODE_CONFIG:  # no output while configuring
            for reg in range(B.ACC_DATA_X_LSB, B.QUA_DATA_W_LSB + 8):
                self.regs[reg] = 0
            return
        if new_sample or self._sample is None:
            self._sample = self.motion()
        gyro, accel, quat = self._sample
        units = self.regs[B.UNIT_SEL]
        accel_scale = 1000.0 / 9.80665 if units & 0x01 else B.ACCEL_LSB_PER_M_S2  # mg or m/s^2
        gyro_scale = B.GYRO_LSB_PER_RAD_S if units & 0x02 else 16.0 * 180.0 / np.pi  # rps/dps
        self._put(B.ACC_DATA_X_LSB, np.asarray(accel) * accel_scale)
        self._put(B.GYR_DATA_X_LSB, np.asarray(gyro) * gyro_scale)
        self._put(B.QUA_DATA_W_LSB, np.asarray(quat) * B.QUAT_LSB)

    def _put(self, register: int, values: np.ndarray) -> None:
        for i, v in enumerate(values):
            raw = int(np.clip(round(float(v)), -32768, 32767)) & 0xFFFF
            self.regs[register + 2 * i] = raw & 0xFF
            self.regs[register + 2 * i + 1] = raw >> 8


class EmulatedPca9685(EmulatedDevice):
    def __init__(self) -> None:
        super().__init__()
        self.regs[P.MODE1] = P.SLEEP | P.ALLCALL  # power-on state (datasheet 7.3.1)
        self.regs[P.MODE2] = P.OUTDRV
        self.regs[P.PRE_SCALE] = 0x1E  # 200 Hz at power-on

    def write(self, register: int, data: list[int]) -> None:
        auto_increment = bool(self.regs[P.MODE1] & P.AI)
        for i, value in enumerate(data):
            reg = register + i if auto_increment else register
            if reg == P.PRE_SCALE and not self.regs[P.MODE1] & P.SLEEP:
                continue  # ignored unless asleep (datasheet 7.3.5)
            if reg == P.MODE1:
                value &= ~P.RESTART & 0xFF  # RESTART clears itself once written
            self.regs[reg] = value & 0xFF

    def pulse_us(self, channel: int) -> float | None:
        """The pulse width on an output, None while the oscillator sleeps (no pulses)."""
        if self.regs[P.MODE1] & P.SLEEP:
            return None
        base = P.LED0_ON_L + 4 * channel
        on = self.regs[base] | ((self.regs[base + 1] & 0x0F) << 8)
        off = self.regs[base + 2] | ((self.regs[base + 3] & 0x0F) << 8)
        return pulse_from_counts((off - on) % 4096, self.regs[P.PRE_SCALE])


class EmulatedI2CBus:
    """An I2C bus with devices at addresses; `fail(n)` makes the next n transfers fail (EIO),
    `unplug(addr)` makes a device stop answering (EREMOTEIO, as a NACK does)."""

    def __init__(self) -> None:
        self.devices: dict[int, EmulatedDevice] = {}
        self.lock = threading.Lock()
        self.failures_left = 0
        self.unplugged: set[int] = set()
        self.transfers = 0

    def attach(self, address: int, device: EmulatedDevice) -> None:
        self.devices[address] = device

    def fail(self, transfers: int) -> None:
        with self.lock:
            self.failures_left = transfers

    def unplug(self, address: int, unplugged: bool = True) -> None:
        with self.lock:
            (self.unplugged.add if unplugged else self.unplugged.discard)(address)

    def _device(self, address: int) -> EmulatedDevice:
        self.transfers += 1
        if self.failures_left > 0:
            self.failures_left -= 1
            raise OSError(errno.EIO, "Input/output error (emulated)")
        if address in self.unplugged or address not in self.devices:
            raise OSError(errno.EREMOTEIO, "Remote I/O error (emulated: no ACK)")
        return self.devices[address]

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        with self.lock:
            return self._device(i2c_addr).read(register, 1)[0]

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        with self.lock:
            self._device(i2c_addr).write(register, [value])

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        with self.lock:
            return self._device(i2c_addr).read(register, length)

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: list[int]) -> None:
        with self.lock:
            self._device(i2c_addr).write(register, list(data))

    def close(self) -> None:
        pass


class EmulatedGondola:
    """The emulated bus wired like the gondola: the PCA9685's pulses drive the simulated blimp
    (through the channel map, inverted) and the BNO055 reads its IMU (through the mounting,
    inverted). The blimp advances one IMU period per accelerometer read (the driver reads once
    per sample), so the emulation runs on the driver's own sample clock."""

    def __init__(self, hardware: HardwareConfig | None = None, seed: int = 0) -> None:
        from services.common.vehicle import VehicleParams
        from services.driver.plant import PlantConfig, SimPlant

        self.hw = hardware or HardwareConfig()
        self.plant = SimPlant(VehicleParams(), PlantConfig(seed=seed))
        self.mounting = Mounting(self.hw.imu_axes)
        self.bus = EmulatedI2CBus()
        self.imu = EmulatedBno055(self._motion)
        self.pwm = EmulatedPca9685()
        self.bus.attach(self.hw.bno055_address, self.imu)
        self.bus.attach(self.hw.pca9685_address, self.pwm)
        self.throttle_history: list[tuple[float, ...]] = []

    def motor_throttle(self) -> tuple[float, ...]:
        out = []
        for motor in self.hw.motors:
            pulse = self.pwm.pulse_us(motor.channel)
            out.append(0.0 if pulse is None else throttle_from_pulse(pulse, motor))
        return tuple(out)

    def _motion(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        throttle = self.motor_throttle()
        self.throttle_history.append(throttle)
        self.plant.apply(throttle)
        self.plant.advance()
        reading = self.plant.imu_reading()
        to_sensor = self.mounting.body_from_sensor.T
        return (to_sensor @ np.asarray(reading.gyro_rad_s),
                to_sensor @ np.asarray(reading.accel_m_s2),
                self.mounting.sensor_attitude(np.asarray(reading.attitude)))
