"""The driver's backend interface (`DriverBackend`): both backends implement it, and the driver's
loop needs nothing beyond it: a backend that declares only the protocol's members is flown by
the real service loop, its fault reported as DEGRADED, its counters in the heartbeat, and its
motors left neutral on exit."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from lab.emulation.hardware import EmulatedGondola
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.topics import HEARTBEAT, IMU, SIM_TRUTH
from services.common.memory_bus import MemoryBus
from services.common.runtime import ServiceRuntime
from services.driver import service
from services.driver.backend import DriverBackend
from services.driver.config import DriverConfig
from services.driver.hardware.backend import HardwareBackend
from services.driver.physics.imu import ImuReading
from services.driver.sim_backend import SimBackend


def test_sim_and_hardware_backends_implement_the_protocol():
    gondola = EmulatedGondola()
    hardware = HardwareBackend(DriverConfig(backend="hardware"), bus=gondola.bus,
                               hardware=gondola.hw, sleep=lambda s: None)
    sim = SimBackend(DriverConfig())
    assert isinstance(sim, DriverBackend) and isinstance(hardware, DriverBackend)
    assert sim.has_truth and not hardware.has_truth
    with pytest.raises(RuntimeError, match="no ground truth"):
        hardware.truth()


class MinimalBackend:
    """Exactly the protocol's members: no sample for the first `faulty_steps` advances."""

    has_truth = False

    def __init__(self, faulty_steps: int) -> None:
        self.steps = 0
        self.faulty_steps = faulty_steps
        self.sample_ok = False
        self.fault: str | None = "warming up"
        self.applied: list[tuple[float, ...]] = []
        self.neutral_calls = 0

    @property
    def time_s(self) -> float:
        return 0.01 * self.steps

    def advance(self) -> None:
        self.steps += 1
        healthy = self.steps > self.faulty_steps
        self.sample_ok, self.fault = (True, None) if healthy else (False, "warming up")

    def imu_reading(self) -> ImuReading:
        return ImuReading(gyro_rad_s=(0.0, 0.0, 0.0), accel_m_s2=(0.0, 0.0, -9.81),
                          attitude=(1.0, 0.0, 0.0, 0.0))

    def truth(self) -> dict[str, object]:
        raise AssertionError("has_truth is False: the loop must not ask")

    def apply(self, throttle_norm: np.ndarray | tuple[float, ...]) -> None:
        self.applied.append(tuple(float(x) for x in throttle_norm))

    def neutral(self) -> None:
        self.neutral_calls += 1

    def counters(self) -> dict[str, int]:
        return {"minimal_steps": self.steps}


@pytest.mark.timeout(60)
def test_the_driver_loop_runs_a_backend_through_the_protocol_alone():
    backend = MinimalBackend(faulty_steps=30)
    assert isinstance(backend, DriverBackend)
    hub: dict = {}
    bus, ground = MemoryBus("proto", hub), MemoryBus("proto", hub)
    lock = threading.Lock()
    beats: list[Heartbeat] = []
    imu: list[ImuSample] = []
    truth: list[object] = []

    def keep(into: list):
        def callback(message, _key: str) -> None:
            with lock:
                into.append(message)
        return callback

    ground.subscribe(HEARTBEAT, keep(beats), service="driver")
    ground.subscribe(IMU, keep(imu))
    ground.subscribe(SIM_TRUTH, keep(truth))
    config = DriverConfig(vehicle_id="proto", imu_rate_hz=100.0)
    runtime = ServiceRuntime(bus, "driver", heartbeat_period_s=0.02)
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(service.run(config, bus, runtime,
                                                                       backend=backend)))

    def until(condition, what: str) -> None:
        deadline = time.monotonic() + 15.0
        while True:
            with lock:
                if condition():
                    return
            assert time.monotonic() < deadline, f"not seen within 15 s: {what}"
            time.sleep(0.01)

    thread.start()
    try:
        until(lambda: any(b.state is ServiceState.DEGRADED for b in beats), "DEGRADED while "
              "the backend reports a fault")
        with lock:
            assert imu == []  # no sample while the backend has none
        until(lambda: len(imu) >= 5, "IMU samples once the backend has them")
        until(lambda: beats[-1].state is ServiceState.RUNNING, "RUNNING again")
        until(lambda: beats[-1].counters.get("minimal_steps", 0) > 30, "the backend's counters "
              "in the heartbeat")
    finally:
        runtime.stop.set()
        thread.join(timeout=10)
    assert result == [0]
    with lock:
        assert truth == []  # has_truth False: no truth topic
        assert all(s.header.stamp_s > 0.3 - 1e-9 for s in imu)  # stamped with time_s
    assert backend.applied[-1] == (0.0,) * 6 and backend.neutral_calls >= 1
