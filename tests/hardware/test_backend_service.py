"""The driver service on the hardware backend, on EMULATED I2C devices (the bus, a BNO055 and a
PCA9685 modelled from their register maps, coupled to the simulated blimp): calibration state
in the heartbeat, an I2C error mid-flight (motors neutral, error reported, retry), the motor
watchdog in the same process, --dry-run, and a full session with the controller flying the
emulated hardware over Zenoh."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from lab.emulation.hardware import EmulatedGondola
from schemas.common import Header
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.topics import HEARTBEAT, IMU, MOTOR_COMMAND
from services.common.memory_bus import MemoryBus
from services.common.runtime import ServiceRuntime
from services.driver import service
from services.driver.config import DriverConfig
from services.driver.hardware import bno055 as B
from services.driver.hardware.backend import HardwareBackend
from services.driver.hardware.config import HardwareConfig
from services.driver.hardware.dryrun import dry_run_report
from tests.helpers.procs import run_blimp

CONFIG = DriverConfig(backend="hardware", vehicle_id="hw")


def _wait(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"{what}: not within {timeout_s} s"
        time.sleep(0.01)


class Seen:
    def __init__(self, bus: MemoryBus) -> None:
        self.lock = threading.Lock()
        self.beats: list[Heartbeat] = []
        self.imu: list[ImuSample] = []
        bus.subscribe(HEARTBEAT, self._beat, service="driver")
        bus.subscribe(IMU, self._imu)

    def _beat(self, message: Heartbeat, _key: str) -> None:
        with self.lock:
            self.beats.append(message)

    def _imu(self, message: ImuSample, _key: str) -> None:
        with self.lock:
            self.imu.append(message)

    def last_beat(self) -> Heartbeat | None:
        with self.lock:
            return self.beats[-1] if self.beats else None

    def imu_count(self) -> int:
        with self.lock:
            return len(self.imu)


@contextmanager
def driver_on_emulation(
    gondola: EmulatedGondola,
) -> Iterator[tuple[MemoryBus, Seen, HardwareBackend]]:
    hub: dict = {}
    bus = MemoryBus("hw", hub)
    probe = MemoryBus("hw", hub)
    seen = Seen(probe)
    runtime = ServiceRuntime(bus, "driver", heartbeat_period_s=0.05)
    backend = HardwareBackend(CONFIG, bus=gondola.bus, hardware=gondola.hw, sleep=lambda s: None)
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(service.run(CONFIG, bus, runtime,
                                                                       backend=backend)))
    thread.start()
    try:
        yield probe, seen, backend
    finally:
        runtime.stop.set()
        thread.join(timeout=10)
        assert not thread.is_alive() and result == [0]


class Commander:
    """Publishes armed motor commands at 100 Hz from a thread until stopped (the controller)."""

    def __init__(self, bus: MemoryBus, throttle: tuple[float, ...]) -> None:
        self.bus, self.throttle = bus, throttle
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        pub, seq = self.bus.publisher(MOTOR_COMMAND), 0
        while not self.stop.wait(0.01):
            pub.put(MotorCommand(header=Header(source="controller", seq=seq, stamp_s=seq * 0.01),
                                 armed=True, throttle_norm=self.throttle))
            seq += 1

    def __enter__(self) -> Commander:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(timeout=2)


THROTTLE = (0.5, 0.5, 0.0, 0.0, 0.4, 0.4)
NEUTRAL_US = (1000.0, 1000.0, 1000.0, 1000.0, 1500.0, 1500.0)
COUNT_US = 20000 / 4096  # one PCA9685 count at 50 Hz


def _pulses(gondola: EmulatedGondola) -> list[float]:
    return [gondola.pwm.pulse_us(m.channel) or 0.0 for m in gondola.hw.motors]


def _is_neutral(gondola: EmulatedGondola) -> bool:
    return all(abs(p - n) <= COUNT_US for p, n in zip(_pulses(gondola), NEUTRAL_US, strict=True))


@pytest.mark.timeout(30)
def test_calibration_state_and_samples_in_body_axes():
    gondola = EmulatedGondola()
    gondola.imu.calibration = B.Calibration(system=2, gyro=3, accel=1, mag=0)
    with driver_on_emulation(gondola) as (_bus, seen, _backend):
        _wait(lambda: seen.imu_count() > 20, 5, "IMU samples")
        _wait(lambda: (b := seen.last_beat()) is not None and "imu_calib_sys" in b.counters,
              5, "a heartbeat with the calibration")
        beat = seen.last_beat()
        assert _is_neutral(gondola)  # no motor command yet: neutral from the first write
    assert beat.state is ServiceState.RUNNING
    assert (beat.counters["imu_calib_sys"], beat.counters["imu_calib_gyro"],
            beat.counters["imu_calib_accel"], beat.counters["imu_calib_mag"]) == (2, 3, 1, 0)
    sample = seen.imu[-1]
    # The emulated blimp hangs level at rest: specific force -g on body z (FRD), level attitude.
    assert sample.accel_m_s2[2] == pytest.approx(-9.81, abs=0.2)
    assert abs(sample.accel_m_s2[0]) < 0.2 and abs(sample.accel_m_s2[1]) < 0.2
    assert sample.attitude is not None and sample.attitude[0] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.timeout(30)
def test_i2c_error_mid_flight_neutral_reported_retried():
    gondola = EmulatedGondola()
    with driver_on_emulation(gondola) as (bus, seen, backend), Commander(bus, THROTTLE):
        _wait(lambda: not _is_neutral(gondola), 5, "motors following the commands")
        assert _pulses(gondola)[0] == pytest.approx(1500.0, abs=COUNT_US)  # 0.5 of a one-way ESC
        samples_before = seen.imu_count()
        gondola.bus.unplug(gondola.hw.bno055_address)  # the IMU stops answering mid-flight
        _wait(lambda: _is_neutral(gondola), 2, "motors neutral after the I2C error")
        _wait(lambda: (b := seen.last_beat()) is not None and b.state is ServiceState.DEGRADED,
              3, "the error reported in the heartbeat")
        degraded = seen.last_beat()
        stalled = seen.imu_count()
        time.sleep(0.3)
        assert seen.imu_count() == stalled  # no samples while the IMU is gone: no stale attitude
        assert _is_neutral(gondola)  # and the commands still arriving do not reach the motors
        gondola.bus.unplug(gondola.hw.bno055_address, False)
        _wait(lambda: backend.fault is None, 3, "the retry finding the IMU again")
        _wait(lambda: not _is_neutral(gondola), 2, "motors following the commands again")
        _wait(lambda: seen.last_beat().state is ServiceState.RUNNING, 3, "RUNNING again")
        assert seen.imu_count() > stalled
        gondola.bus.fail(2)  # a transient glitch: two failed transfers
        _wait(lambda: backend.stats["i2c_recoveries"] >= 2, 3, "recovery from the glitch")
    assert samples_before > 0
    assert degraded.counters["i2c_errors"] >= 1 and degraded.counters["hardware_fault"] == 1
    assert backend.stats["i2c_errors"] >= 2


@pytest.mark.timeout(30)
def test_motor_watchdog_in_the_same_process():
    gondola = EmulatedGondola()
    with driver_on_emulation(gondola) as (bus, _seen, _backend):
        with Commander(bus, THROTTLE):
            _wait(lambda: not _is_neutral(gondola), 5, "motors following the commands")
        stopped = time.monotonic()  # the "controller" died: no more commands
        _wait(lambda: _is_neutral(gondola), 2, "the motor watchdog")
        took_s = time.monotonic() - stopped
    assert took_s >= 0.2  # the 0.25 s timeout (not a transport artefact)
    assert _is_neutral(gondola)  # and the exit path left them neutral


@pytest.mark.timeout(30)
def test_exit_leaves_the_motors_neutral():
    gondola = EmulatedGondola()
    with driver_on_emulation(gondola) as (bus, _seen, _backend), Commander(bus, THROTTLE):
        _wait(lambda: not _is_neutral(gondola), 5, "motors following the commands")
        # leaving the with-block stops the service while commands still arrive
    assert _is_neutral(gondola)


def test_missing_devices_start_degraded_not_crashing():
    gondola = EmulatedGondola()
    gondola.bus.unplug(gondola.hw.pca9685_address)
    backend = HardwareBackend(CONFIG, bus=gondola.bus, hardware=gondola.hw, sleep=lambda s: None)
    assert backend.fault is not None and not backend.sample_ok
    assert backend.counters()["hardware_fault"] == 1


def test_dry_run_lists_devices_and_plan_without_writing():
    gondola = EmulatedGondola()
    gondola.imu.calibration = B.Calibration(3, 3, 3, 1)
    before = bytes(gondola.pwm.regs), bytes(gondola.imu.regs)
    report, ok = dry_run_report(CONFIG, bus=gondola.bus)
    assert ok, report
    assert "0x28: BNO055; calibration sys 3 gyro 3 accel 3 mag 1" in report
    assert "0x40: PCA9685; MODE1 0x11 (asleep: no pulses)" in report
    assert "front_right  channel  0" in report and "PRE_SCALE 121" in report
    after = bytes(gondola.pwm.regs), bytes(gondola.imu.regs)[:0x08]
    assert after == (before[0], before[1][:0x08])  # nothing written
    gondola.bus.unplug(0x28)
    report, ok = dry_run_report(CONFIG, bus=gondola.bus)
    assert not ok and "0x28: no BNO055 answers" in report


@pytest.mark.timeout(60)
def test_cli_dry_run_and_bad_hardware_table(tmp_path):
    result = run_blimp("driver", "--backend", "hardware", "--dry-run", timeout_s=45)
    assert result.returncode in (0, 1), result.stderr
    assert "would: set the PCA9685 to 50.0 Hz" in result.stdout
    bad = tmp_path / "v.toml"
    bad.write_text("[hardware]\nimu_axes = ['x', 'y', '-z']\n")
    result = run_blimp("driver", "--backend", "hardware", "--vehicle-file", str(bad), timeout_s=45)
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and "mirror image" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_hardware_config_rejects_two_motors_on_one_channel():
    from services.driver.hardware.config import MotorChannel

    motors = tuple(MotorChannel(channel=0 if i < 2 else i) for i in range(6))
    with pytest.raises(ValueError, match="channel used twice"):
        HardwareConfig(motors=motors)
