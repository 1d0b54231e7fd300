"""The driver's hardware backend: the BNO055 as the IMU source, the PCA9685's six ESC channels as
the motor sink: a `DriverBackend` (services.driver.backend) like the sim backend, so the driver
service (and its motor watchdog) is the same process for both.

I2C errors never stop the driver: on any OSError the motors are set neutral (best effort: the
bus may be what failed), the error is counted and reported in the heartbeat (state DEGRADED, the
reason in the log), no IMU sample is published (so the controller's IMU-loss failsafe holds
neutral too), and both devices are set up again every `i2c_retry_s` until they answer.
Known limit: the PCA9685 keeps its last pulses if the bus dies outright; wire its OE pin or use
ESCs with a signal-loss timeout for that case (README, Deployment).
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable

import numpy as np

from services.driver.config import DriverConfig
from services.driver.hardware.bno055 import Bno055, Bno055Reading
from services.driver.hardware.config import HardwareConfig, load_hardware_config
from services.driver.hardware.i2c import I2CBus, open_bus
from services.driver.hardware.mounting import Mounting
from services.driver.hardware.pca9685 import Pca9685
from services.driver.hardware.pwm import counts_for, pulse_us
from services.driver.physics.imu import ImuReading

log = logging.getLogger("driver.hardware")
NEUTRAL = np.zeros(6)


class HardwareBackend:
    """A `DriverBackend` (services.driver.backend) on I2C devices."""

    has_truth = False  # no ground truth on a real vehicle

    def __init__(self, config: DriverConfig, bus: I2CBus | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 hardware: HardwareConfig | None = None,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.hw = hardware or load_hardware_config(config.vehicle_file)
        self.bus = bus if bus is not None else open_bus(self.hw.i2c_bus)
        self.imu = Bno055(self.bus, self.hw.bno055_address, sleep=sleep)
        self.pwm = Pca9685(self.bus, self.hw.pca9685_address, sleep=sleep)
        self.mounting = Mounting(self.hw.imu_axes)
        self._clock = clock
        self._t0_s = clock()
        self.fault: str | None = "not set up yet"
        self.sample_ok = False
        self._retry_at_s = 0.0
        self._reading: ImuReading | None = None
        self.last_pulses_us: tuple[float, ...] | None = None
        self.stats = {"i2c_errors": 0, "i2c_recoveries": 0, "imu_reads": 0,
                      "imu_calib_sys": 0, "imu_calib_gyro": 0, "imu_calib_accel": 0,
                      "imu_calib_mag": 0, "hardware_fault": 1}
        self._set_up()
        if self.fault is None:
            self.advance()

    # -- the backend interface --------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """The vehicle clock on hardware: monotonic time since the driver started."""
        return self._clock() - self._t0_s

    def advance(self) -> None:
        """Take the next IMU sample (or, after an error, retry the set-up when it is due)."""
        self.sample_ok = False
        if self.fault is not None:
            if self._clock() >= self._retry_at_s:
                self._set_up()
            if self.fault is not None:
                return
        try:
            raw = self.imu.read()
        except OSError as exc:
            self._on_error("IMU read", exc)
            return
        self._reading = self._to_body(raw)
        self.stats["imu_reads"] += 1
        c = raw.calibration
        self.stats.update(imu_calib_sys=c.system, imu_calib_gyro=c.gyro,
                          imu_calib_accel=c.accel, imu_calib_mag=c.mag)
        self.sample_ok = True

    def imu_reading(self) -> ImuReading:
        if self._reading is None:
            raise RuntimeError("no IMU sample yet")
        return self._reading

    def truth(self) -> dict[str, object]:
        raise RuntimeError("a real vehicle has no ground truth (has_truth is False)")

    def apply(self, throttle_norm: np.ndarray | tuple[float, ...]) -> None:
        if self.fault is not None:
            return  # neutral was attempted when the fault happened; retried with the set-up
        try:
            self._write(throttle_norm)
        except OSError as exc:
            self._on_error("motor write", exc)

    def neutral(self) -> None:
        """Motors neutral, best effort (called on every exit path of the driver)."""
        try:
            self._write(NEUTRAL)
        except OSError as exc:
            log.error("could not set the motors neutral: %s", exc)

    def counters(self) -> dict[str, int]:
        self.stats["hardware_fault"] = int(self.fault is not None)
        return dict(self.stats)

    # -- internals ----------------------------------------------------------------------------
    def _write(self, throttle_norm: np.ndarray | tuple[float, ...]) -> None:
        prescale = self.pwm.prescale
        if prescale is None:
            raise OSError("PCA9685 not set up")
        pulses = tuple(pulse_us(t, m) for t, m in zip(throttle_norm, self.hw.motors, strict=True))
        for pulse, motor in zip(pulses, self.hw.motors, strict=True):
            self.pwm.set_counts(motor.channel, counts_for(pulse, prescale))
        self.last_pulses_us = pulses

    def _to_body(self, raw: Bno055Reading) -> ImuReading:
        return ImuReading(
            gyro_rad_s=tuple(self.mounting.vector(raw.gyro_rad_s).tolist()),
            accel_m_s2=tuple(self.mounting.vector(raw.accel_m_s2).tolist()),
            attitude=tuple(self.mounting.attitude(raw.quaternion).tolist()),
        )

    def _set_up(self) -> None:
        was = self.fault
        try:
            self.pwm.configure(self.hw.pwm_frequency_hz)
            self._write(NEUTRAL)  # ESCs see neutral first, always
            self.imu.configure(self.hw.imu_fusion_mode)
        except OSError as exc:
            self._on_error("set-up", exc, first=was == "not set up yet")
            return
        self.fault = None
        if was != "not set up yet":
            self.stats["i2c_recoveries"] += 1
            log.warning("I2C devices answer again: IMU and motors back (after: %s)", was)
        else:
            log.info("BNO055 at 0x%02x (%s), PCA9685 at 0x%02x (%.1f Hz): ready",
                     self.hw.bno055_address, self.hw.imu_fusion_mode, self.hw.pca9685_address,
                     self.hw.pwm_frequency_hz)

    def _on_error(self, what: str, exc: OSError, first: bool = False) -> None:
        self.stats["i2c_errors"] += 1
        reason = f"{what}: {exc.strerror or exc}"
        if self.fault is None or first:
            log.error("I2C error (%s): motors neutral, no IMU samples, retrying every %.1f s",
                      reason, self.hw.i2c_retry_s)
        self.fault = reason
        self.sample_ok = False
        self._retry_at_s = self._clock() + self.hw.i2c_retry_s
        with contextlib.suppress(OSError):  # the bus may be down; the set-up retry writes it first
            self._write(NEUTRAL)
