"""BNO055 and PCA9685 drivers against EMULATED devices (register maps from the datasheets).

Expected values come from physics and the datasheets, not from the code under test: a level
blimp at rest feels +g up along the chip's z; a nose-right turn is a negative rate about the
chip's z (up) and a positive one about body z (down); 1500 us at 50 Hz is 1500/20000 of 4096
counts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.emulation.hardware import EmulatedBno055, EmulatedI2CBus, EmulatedPca9685
from services.driver.hardware import bno055 as B
from services.driver.hardware import pca9685 as P
from services.driver.hardware.bno055 import Bno055
from services.driver.hardware.config import HardwareConfig, MotorChannel, load_hardware_config
from services.driver.hardware.mounting import Mounting
from services.driver.hardware.pca9685 import Pca9685
from services.driver.hardware.pwm import counts_for, prescale_for, pulse_us, throttle_from_pulse
from services.driver.physics.kinematics import euler_from_quaternion, quaternion_multiply

G = 9.80665


def _q_axis(axis: tuple[float, float, float], angle_rad: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return np.array([math.cos(angle_rad / 2), *(math.sin(angle_rad / 2) * a)])


# The chip lying top up with its x to the north: sensor-to-ENU is a +90 degree turn about up.
LEVEL_NORTH = _q_axis((0, 0, 1), math.pi / 2)


def _bno(motion) -> tuple[EmulatedI2CBus, EmulatedBno055, Bno055]:
    bus = EmulatedI2CBus()
    device = EmulatedBno055(motion)
    bus.attach(0x28, device)
    return bus, device, Bno055(bus, 0x28, sleep=lambda s: None)


def test_bno055_configure_sets_si_units_and_imuplus():
    _bus, device, imu = _bno(lambda: (np.zeros(3), np.zeros(3), LEVEL_NORTH))
    imu.configure("imuplus")
    assert device.regs[B.UNIT_SEL] == 0b0000_0110  # m/s^2, rad/s, radians, Windows orientation
    assert device.regs[B.OPR_MODE] == B.MODE_IMUPLUS == 0x08


def test_bno055_refuses_another_chip():
    bus, device, imu = _bno(lambda: (np.zeros(3), np.zeros(3), LEVEL_NORTH))
    device.regs[B.CHIP_ID] = 0x55
    with pytest.raises(OSError, match="chip id 0x55"):
        imu.configure()


def test_bno055_scaling_of_raw_registers():
    gyro, accel = np.array([0.5, -0.25, 1.0]), np.array([1.0, -2.0, G])
    _bus, device, imu = _bno(lambda: (gyro, accel, LEVEL_NORTH))
    imu.configure()
    reading = imu.read()
    raw = device.regs
    # Datasheet: gyro 900 LSB per rad/s, accel 100 LSB per m/s^2, quaternion 2^14 LSB
    assert raw[B.GYR_DATA_X_LSB] | raw[B.GYR_DATA_X_LSB + 1] << 8 == 450
    assert raw[B.ACC_DATA_X_LSB + 4] | raw[B.ACC_DATA_X_LSB + 5] << 8 == 981
    np.testing.assert_allclose(reading.gyro_rad_s, gyro, atol=1 / 900)
    np.testing.assert_allclose(reading.accel_m_s2, accel, atol=0.01)
    np.testing.assert_allclose(reading.quaternion, LEVEL_NORTH, atol=2 / 2**14)


def test_power_on_units_would_be_wrong_without_configure():
    # The emulation encodes in the units UNIT_SEL says: a driver that skipped the unit set-up
    # reads degrees/s as if rad/s. This is what configure() prevents.
    _bus, device, imu = _bno(lambda: (np.array([0.0, 0.0, 1.0]), np.zeros(3), LEVEL_NORTH))
    device.regs[B.OPR_MODE] = B.MODE_IMUPLUS  # fusion on, units left at power-on (dps)
    assert imu.read().gyro_rad_s[2] == pytest.approx(math.degrees(1.0) * 16 / 900, rel=1e-3)


def test_no_fusion_output_in_config_mode_is_an_error_not_a_zero_attitude():
    _bus, _device, imu = _bno(lambda: (np.zeros(3), np.zeros(3), LEVEL_NORTH))
    with pytest.raises(OSError, match="fusion not running"):
        imu.read()


def test_calibration_state_bits():
    _bus, device, imu = _bno(lambda: (np.zeros(3), np.zeros(3), LEVEL_NORTH))
    imu.configure()
    device.calibration = B.Calibration(system=3, gyro=2, accel=1, mag=0)
    assert imu.read().calibration == B.Calibration(3, 2, 1, 0)
    assert device.regs[B.CALIB_STAT] == 0b11_10_01_00


class TestMounting:
    mounting = Mounting(("x", "-y", "-z"))  # chip x forward, top face up (the default)

    def test_level_at_rest_facing_north(self):
        assert np.allclose(self.mounting.vector([0, 0, G]), [0, 0, -G])  # FRD: -g on z
        roll, pitch, yaw = euler_from_quaternion(self.mounting.attitude(LEVEL_NORTH))
        assert abs(roll) < 1e-12 and abs(pitch) < 1e-12 and abs(yaw) < 1e-12

    def test_nose_right_turn_is_positive_body_z(self):
        assert np.allclose(self.mounting.vector([0, 0, -0.5]), [0, 0, 0.5])

    def test_nose_up_pitch(self):
        theta = math.radians(10)
        # Nose up: a rotation by -theta about the chip's y (its left): x towards z (up).
        q = quaternion_multiply(LEVEL_NORTH, _q_axis((0, 1, 0), -theta))
        roll, pitch, yaw = euler_from_quaternion(self.mounting.attitude(q))
        assert pitch == pytest.approx(theta, abs=1e-9)
        assert abs(roll) < 1e-9 and abs(yaw) < 1e-9
        # Specific force: g up, seen from a nose-up chip: (g sin theta, 0, g cos theta).
        f_body = self.mounting.vector([G * math.sin(theta), 0, G * math.cos(theta)])
        assert np.allclose(f_body, [G * math.sin(theta), 0, -G * math.cos(theta)])

    def test_facing_east_is_yaw_plus_90(self):
        east = np.array([1.0, 0, 0, 0])  # chip x along ENU x (east), top up: identity
        yaw = euler_from_quaternion(self.mounting.attitude(east))[2]
        assert yaw == pytest.approx(math.pi / 2)

    def test_other_mounting_chip_upside_down_x_backwards(self):
        # Chip upside down (dot down) with its x to the tail: body x = -sensor x, body z = +sensor z
        m = Mounting(("-x", "y", "z"))
        assert np.allclose(m.vector([0, 0, -G]), [0, 0, -G])  # at rest: chip z points down
        assert np.allclose(m.vector([1.0, 0, 0]), [-1.0, 0, 0])

    def test_round_trip_of_the_emulation_inverse(self):
        rng = np.random.default_rng(1)
        for _ in range(20):
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            q = q if q[0] >= 0 else -q
            back = self.mounting.attitude(self.mounting.sensor_attitude(q))
            assert np.allclose(back, q, atol=1e-12)


@pytest.mark.parametrize("axes", [("x", "y", "-z"), ("x", "x", "-z"), ("y", "-z", "w")])
def test_mounting_must_be_a_rotation(axes):
    with pytest.raises(ValueError):
        HardwareConfig(imu_axes=axes)


def test_pca9685_configure_for_50_hz():
    bus = EmulatedI2CBus()
    device = EmulatedPca9685()
    bus.attach(0x40, device)
    pwm = Pca9685(bus, 0x40, sleep=lambda s: None)
    pwm.configure(50.0)
    assert device.regs[P.PRE_SCALE] == 121 == round(25e6 / (4096 * 50)) - 1  # datasheet eq. 1
    assert not device.regs[P.MODE1] & P.SLEEP and device.regs[P.MODE1] & P.AI
    pwm.set_counts(3, counts_for(1500.0, pwm.prescale))
    assert device.pulse_us(3) == pytest.approx(1500.0, abs=20000 / 4096)


def test_pca9685_prescale_ignored_while_awake():
    device = EmulatedPca9685()
    device.regs[P.MODE1] = P.AI  # awake
    device.write(P.PRE_SCALE, [3])
    assert device.regs[P.PRE_SCALE] == 0x1E


def test_pulse_widths_for_one_way_and_reversible_escs():
    one_way = MotorChannel(channel=0, pwm_neutral_us=1000)
    reversible = MotorChannel(channel=4, pwm_neutral_us=1500)
    reversed_prop = MotorChannel(channel=5, pwm_neutral_us=1500, direction=-1)
    assert pulse_us(0.0, one_way) == 1000 and pulse_us(0.5, one_way) == 1500
    assert pulse_us(-0.7, one_way) == 1000  # a one-way ESC cannot reverse: clamped at stop
    assert pulse_us(1.0, reversible) == 2000 and pulse_us(-1.0, reversible) == 1000
    assert pulse_us(0.5, reversed_prop) == 1250
    assert pulse_us(3.0, one_way) == 2000  # never beyond the ESC's range
    for motor in (reversible, reversed_prop):
        assert throttle_from_pulse(pulse_us(0.3, motor), motor) == pytest.approx(0.3)
    assert prescale_for(400) == 14


def test_vehicle_file_table_loads_and_bad_tables_are_one_line(tmp_path):
    from tests.helpers.procs import REPO

    assert load_hardware_config(REPO / "deploy/vehicles/gt-mab-hardware.toml") == HardwareConfig()
    bad = tmp_path / "bad.toml"
    bad.write_text("[hardware]\nmotors = [{ channel = 0 }]\n")
    with pytest.raises(ValueError, match=r"bad.toml: hardware.*motors: need 6 channels") as err:
        load_hardware_config(bad)
    assert "\n" not in str(err.value)
