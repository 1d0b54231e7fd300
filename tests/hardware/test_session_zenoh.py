"""A full session on EMULATED hardware: the real controller and a scripted pilot (processes)
fly the driver's hardware backend over Zenoh; the driver's I2C bus is the emulated gondola (the
PCA9685's pulses drive the simulated blimp, the BNO055 reads it), so what is checked is what a
real gondola would do: the ESC pulses and the motion they cause."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from lab.emulation.hardware import EmulatedGondola
from services.common.bus import ZenohBus
from services.common.runtime import ServiceRuntime
from services.common.zenoh_config import ZenohSettings, build_config
from services.driver import service
from services.driver.config import DriverConfig
from services.driver.hardware.backend import HardwareBackend
from tests.helpers.procs import BLIMP, free_port, spawn

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
ONE_COUNT = 20000 / 4096 / 500  # one PCA9685 count at 50 Hz, as a reversible ESC's throttle


@pytest.mark.timeout(90)
def test_controller_flies_the_emulated_gondola_over_zenoh(tmp_path):
    vehicle = "hwsession"
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    maneuver = tmp_path / "fly.txt"
    maneuver.write_text("0.0 0 0 0 0 arm\n1.0 0.6 0 0 0\n6.0 neutral\n7.0 neutral disarm\n"
                        "8.0 end\n")
    gondola = EmulatedGondola()
    config = DriverConfig(backend="hardware", vehicle_id=vehicle)
    result: list[int] = []
    with spawn(*BLIMP, "router", "--listen", endpoint) as router:
        assert router.poll() is None
        settings = ZenohSettings(mode="client", connect=(endpoint,),  # wait for the router
                                 extra_json5={"connect/timeout_ms": "-1"})
        with ZenohBus(build_config(settings), vehicle) as bus:
            runtime = ServiceRuntime(bus, "driver")
            backend = HardwareBackend(config, bus=gondola.bus, hardware=gondola.hw,
                                      sleep=lambda s: None)
            driver = threading.Thread(
                target=lambda: result.append(service.run(config, bus, runtime, backend=backend)))
            driver.start()
            try:
                with spawn(*BLIMP, "controller", "--vehicle-id", vehicle, "--zenoh-mode", "client",
                           "--connect", endpoint, "--flight-mode", "assist") as controller, \
                     spawn(*BLIMP, "pilot", "--vehicle-id", vehicle, "--zenoh-mode", "client",
                           "--connect", endpoint, "--input", f"script:{maneuver}",
                           "--set", "wait_for_vehicle=true") as pilot:
                    # The script arms at 0 s, flies forward 1-6 s, disarms at 7 s, ends at 8 s
                    # (the pilot then holds neutral until stopped).
                    armed_seen = False
                    deadline = time.monotonic() + 45
                    while True:
                        recent = np.array(gondola.throttle_history[-50:] or [[0.0] * 6])
                        armed_seen |= bool(recent[:, 0].max() > 0.2)
                        if armed_seen and np.allclose(recent, 0.0, atol=ONE_COUNT):
                            break
                        assert controller.poll() is None and pilot.poll() is None
                        assert time.monotonic() < deadline, (
                            f"not flown then neutral within 45 s (armed seen: {armed_seen})")
                        time.sleep(0.2)
                    # 50 more steps of the emulated blimp (its own clock: one per IMU read) with
                    # both processes still up: nothing falls over after the disarm.
                    settled_at = len(gondola.throttle_history)
                    while len(gondola.throttle_history) < settled_at + 50:
                        assert controller.poll() is None and pilot.poll() is None
                        assert time.monotonic() < deadline + 30, "the driver stopped stepping"
                        time.sleep(0.05)
                    assert controller.poll() is None and pilot.poll() is None
            finally:
                runtime.stop.set()
                driver.join(timeout=10)
    assert result == [0]
    throttle = np.array(gondola.throttle_history)
    forward = throttle[:, 0] + throttle[:, 1]  # front_right + front_left push forward
    assert forward.max() > 0.5, "the controller never drove the forward ESCs"
    # Moved forward under the controller (truth of the emulated blimp, not of the controller)
    assert gondola.plant.state.p_m[0] > 0.3
    assert np.allclose(throttle[-20:], 0.0, atol=ONE_COUNT), "not neutral after the disarm"
    assert backend.stats["i2c_errors"] == 0 and backend.stats["imu_reads"] > 500
