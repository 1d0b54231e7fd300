"""`blimp driver --backend hardware --dry-run`: what is on the bus and what the driver would do.

Reads only (chip ids, calibration, the PWM board's mode and prescaler); writes nothing, so it is
safe with the propellers on.
"""

from __future__ import annotations

from services.common.vehicle import MOTOR_NAMES
from services.driver.config import ClockMode, DriverConfig
from services.driver.hardware import bno055 as B
from services.driver.hardware import pca9685 as P
from services.driver.hardware.config import (
    HardwareConfig,
    HardwareConfigError,
    load_hardware_config,
)
from services.driver.hardware.i2c import I2CBus, device_path, open_bus
from services.driver.hardware.pwm import actual_frequency_hz, prescale_for, pulse_us


def check_hardware_options(config: DriverConfig, need_bus: bool = True) -> HardwareConfig:
    """Raise HardwareConfigError (one line, the CLI's `error:`) for what the hardware cannot do,
    before any session is opened: lockstep, a bad [hardware] table, no I2C device node."""
    if config.clock is ClockMode.LOCKSTEP:
        raise HardwareConfigError("--lockstep is for the sim: real hardware runs in real time")
    hw = load_hardware_config(config.vehicle_file)
    path = device_path(hw.i2c_bus)
    if need_bus and not path.exists():
        raise HardwareConfigError(
            f"--backend hardware: {path} not found (enable I2C, or set [hardware] i2c_bus in the "
            "vehicle file); `--dry-run` lists what the driver would do")
    return hw


def dry_run_report(config: DriverConfig, bus: I2CBus | None = None) -> tuple[str, bool]:
    """(the report, whether both devices answered as expected). Never writes to a device."""
    hw = load_hardware_config(config.vehicle_file)
    lines = [f"hardware backend, vehicle file {config.vehicle_file or '(defaults)'}"]
    if bus is None:
        try:
            bus = open_bus(hw.i2c_bus)
            lines.append(f"  I2C bus {hw.i2c_bus}: {device_path(hw.i2c_bus)}")
        except FileNotFoundError as exc:
            lines.append(f"  I2C bus {hw.i2c_bus}: {exc}")
    else:
        lines.append(f"  I2C bus: {type(bus).__name__} (given)")
    found, ok = _devices(bus, hw) if bus is not None else ([], False)
    lines += found + _plan(config, hw)
    if ok:
        lines.append("devices: OK")
    elif bus is None:
        lines.append("devices: NO I2C BUS; the driver would refuse to start (exit 2)")
    else:
        lines.append("devices: MISSING (see above); the driver would start DEGRADED, motors "
                     "neutral, and retry")
    return "\n".join(lines), ok


def _devices(bus: I2CBus, hw: HardwareConfig) -> tuple[list[str], bool]:
    lines, ok = [], True
    try:
        chip = bus.read_byte_data(hw.bno055_address, B.CHIP_ID)
        calib = B.Calibration.from_register(bus.read_byte_data(hw.bno055_address, B.CALIB_STAT))
        found = "BNO055" if chip == B.CHIP_ID_VALUE else f"not a BNO055 (chip id 0x{chip:02x})"
        ok &= chip == B.CHIP_ID_VALUE
        lines.append(f"  0x{hw.bno055_address:02x}: {found}; calibration sys {calib.system} "
                     f"gyro {calib.gyro} accel {calib.accel} mag {calib.mag} (0-3)")
    except OSError as exc:
        ok = False
        lines.append(f"  0x{hw.bno055_address:02x}: no BNO055 answers ({exc.strerror or exc})")
    try:
        mode1 = bus.read_byte_data(hw.pca9685_address, P.MODE1)
        prescale = bus.read_byte_data(hw.pca9685_address, P.PRE_SCALE)
        lines.append(f"  0x{hw.pca9685_address:02x}: PCA9685; MODE1 0x{mode1:02x}"
                     f"{' (asleep: no pulses)' if mode1 & P.SLEEP else ''}, PRE_SCALE {prescale} "
                     f"({actual_frequency_hz(prescale):.1f} Hz)")
    except OSError as exc:
        ok = False
        lines.append(f"  0x{hw.pca9685_address:02x}: no PCA9685 answers ({exc.strerror or exc})")
    return lines, ok


def _plan(config: DriverConfig, hw: HardwareConfig) -> list[str]:
    want = prescale_for(hw.pwm_frequency_hz)
    lines = [f"would: set the BNO055 to {hw.imu_fusion_mode.upper()} (SI units), read it at "
                 f"{config.imu_rate_hz:g} Hz, body axes x,y,z = sensor {', '.join(hw.imu_axes)}"]
    lines.append(f"would: set the PCA9685 to {actual_frequency_hz(want):.1f} Hz (PRE_SCALE {want}) "
                 "and drive, neutral first:")
    for name, motor in zip(MOTOR_NAMES, hw.motors, strict=True):
        lines.append(f"  {name:<12} channel {motor.channel:>2}  direction {motor.direction:+d}  "
                     f"neutral {pulse_us(0.0, motor):.0f} us  full {pulse_us(1.0, motor):.0f} us"
                     f"  reverse {pulse_us(-1.0, motor):.0f} us")
    lines.append(f"would: set all motors neutral after {config.motor_timeout_s:g} s without a "
                 "valid motor command, on any I2C error (then retry every "
                 f"{hw.i2c_retry_s:g} s) and on exit")
    return lines
