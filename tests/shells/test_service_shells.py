"""The service shells, one suite on both buses: the in-memory bus and real Zenoh sessions.

Each test runs a service's own `run(config, bus, runtime)` on a thread with its own bus, and
talks to it from a second bus (the "ground"), as another process would: it publishes inputs,
subscribes to outputs and queries the parameter queryable. On Zenoh the two buses are two real
sessions over an explicit loopback TCP endpoint (multicast scouting off), in this process; the
cross-process paths are tested in tests/spine and tests/integration. Nothing here is timed:
every wait is "until this is observed, or fail after a hard timeout".
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest

from schemas.common import FailsafeState, Header
from schemas.health import Heartbeat
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.params import ParamReply
from schemas.pilot import PilotCommand
from schemas.topics import (
    CONTROLLER_PARAMS,
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    SIM_TRUTH,
)
from schemas.truth import VehicleTruth
from services.common.bus import Bus, ZenohBus
from services.common.memory_bus import MemoryBus
from services.common.runtime import ServiceRuntime
from services.common.zenoh_config import ZenohSettings, build_config
from services.controller import service as controller_service
from services.controller.service import ControllerConfig
from services.driver import service as driver_service
from services.driver.config import DriverConfig
from tests.helpers.procs import free_port

VEHICLE = "shell1"
WAIT_S = 15.0


# --- the two buses -----------------------------------------------------------------------------

@contextmanager
def memory_buses() -> Iterator[tuple[Bus, Bus]]:
    hub: dict[str, Any] = {}
    with MemoryBus(VEHICLE, hub) as service_bus, MemoryBus(VEHICLE, hub) as ground_bus:
        yield service_bus, ground_bus


@contextmanager
def zenoh_buses() -> Iterator[tuple[Bus, Bus]]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with ZenohBus(build_config(ZenohSettings(listen=(endpoint,))), VEHICLE) as service_bus, \
            ZenohBus(build_config(ZenohSettings(connect=(endpoint,))), VEHICLE) as ground_bus:
        yield service_bus, ground_bus


@pytest.fixture(params=["memory", "zenoh"])
def buses(request: pytest.FixtureRequest) -> Callable[[], Any]:
    if request.param == "zenoh":
        request.applymarker(pytest.mark.zenoh)
        return zenoh_buses
    return memory_buses


# --- helpers -----------------------------------------------------------------------------------

def wait_until(predicate: Callable[[], bool], timeout_s: float = WAIT_S,
               step: Callable[[], None] | None = None) -> bool:
    """Poll `predicate` (calling `step` between polls, e.g. to publish the next input)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        if step is not None:
            step()
        time.sleep(0.01)
    return predicate()


class Collector:
    """Every message of one topic the ground bus received, thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._items: list[Any] = []

    def __call__(self, message: Any, _key: str) -> None:
        with self._lock:
            self._items.append(message)

    @property
    def items(self) -> list[Any]:
        with self._lock:
            return list(self._items)


@contextmanager
def running(service_run: Callable[..., int], config: Any, bus: Bus, ground: Bus,
            service: str, **kwargs: Any) -> Iterator[ServiceRuntime]:
    """Run a service shell on a thread until the block ends; wait for its first heartbeat
    on the ground bus (its subscriptions and queryable are declared before it beats)."""
    beats = Collector()
    ground.subscribe(HEARTBEAT, beats, service=service)
    runtime = ServiceRuntime(bus, service, heartbeat_period_s=0.2)
    result: list[int] = []
    thread = threading.Thread(
        target=lambda: result.append(service_run(config, bus, runtime, **kwargs)),
        name=f"shell-{service}", daemon=True)
    thread.start()
    try:
        assert wait_until(lambda: bool(beats.items)), f"no heartbeat from the {service}"
        yield runtime
    finally:
        runtime.stop.set()
        thread.join(timeout=10)
    assert not thread.is_alive(), f"the {service} did not stop"
    assert result == [0], f"the {service} exited with {result}"


class Flyer:
    """The driver's and the pilot's side of a controller: IMU samples and pilot commands."""

    def __init__(self, ground: Bus) -> None:
        self.imu_pub = ground.publisher(IMU)
        self.pilot_pub = ground.publisher(PILOT_COMMAND)
        self.k = 0
        self.pilot: dict[str, Any] = {}

    def step(self, *, pilot: bool = True) -> None:
        stamp = self.k * 0.01
        if pilot:
            self.pilot_pub.put(PilotCommand(
                header=Header(source="pilot", seq=self.k, stamp_s=stamp), **self.pilot))
        self.imu_pub.put(ImuSample(header=Header(source="driver", seq=self.k, stamp_s=stamp),
                                   gyro_rad_s=(0.0, 0.0, 0.0), accel_m_s2=(0.0, 0.0, -9.81),
                                   attitude=(1.0, 0.0, 0.0, 0.0)))
        self.k += 1


def fly_armed(flyer: Flyer, motors: Collector) -> None:
    """Arm, then hold a surge stick until the horizontal motors turn."""
    flyer.pilot = {"arm": True}
    assert wait_until(lambda: bool(motors.items) and motors.items[-1].armed, step=flyer.step)
    flyer.pilot = {"surge_norm": 0.6}
    assert wait_until(lambda: sum(motors.items[-1].throttle_norm[:4]) > 0, step=flyer.step)


def query(ground: Bus, request: dict[str, Any] | bytes) -> ParamReply:
    payload = request if isinstance(request, bytes) else json.dumps(request).encode()
    [reply] = ground.query(CONTROLLER_PARAMS.key(VEHICLE), payload, timeout_s=5.0)
    return ParamReply.model_validate_json(reply)


@contextmanager
def controller_flown(bus: Bus, ground: Bus) -> Iterator[tuple[Flyer, Collector]]:
    """The controller shell running on `bus`; from `ground`, a `Flyer` for its inputs and the
    motor commands it sends."""
    motors = Collector()
    ground.subscribe(MOTOR_COMMAND, motors)
    flyer = Flyer(ground)
    with running(controller_service.run, ControllerConfig(vehicle_id=VEHICLE), bus, ground,
                 "controller"):
        yield flyer, motors


# --- the controller ----------------------------------------------------------------------------

@pytest.mark.timeout(60)
def test_controller_arms_on_the_pilots_button_flies_the_sticks_and_exits_neutral(buses):
    with buses() as (bus, ground):
        with controller_flown(bus, ground) as (flyer, motors):
            assert wait_until(lambda: bool(motors.items), step=flyer.step)
            assert not motors.items[0].armed, "the controller starts disarmed"
            flyer.pilot = {"arm": True}
            assert wait_until(lambda: motors.items[-1].armed, step=flyer.step), "never armed"
            flyer.pilot = {"surge_norm": 0.6}
            assert wait_until(lambda: motors.items[-1].armed and sum(
                motors.items[-1].throttle_norm[:4]) > 0, step=flyer.step), "surge not flown"
        # The shell has returned: its last words must be a disarmed, neutral command.
        assert wait_until(lambda: not motors.items[-1].armed), "exit did not disarm the motors"
        last: MotorCommand = motors.items[-1]
        assert all(t == 0.0 for t in last.throttle_norm), "exit leaves motors neutral"


@pytest.mark.timeout(60)
def test_parameter_queryable_answers_get_and_set_and_refuses_a_bad_value(buses):
    with buses() as (bus, ground), running(
            controller_service.run, ControllerConfig(vehicle_id=VEHICLE), bus, ground,
            "controller"):
        got = query(ground, {"op": "get"})
        assert got.ok and got.values["window.balancing_s"] == 0.1
        kp = got.values["balancing.kp_n_per_rad"]

        done = query(ground, {"op": "set", "source": "ground",
                              "values": {"balancing.kp_n_per_rad": kp + 0.1}})
        assert done.ok and done.values["balancing.kp_n_per_rad"] == pytest.approx(kp + 0.1)

        refused = query(ground, {"op": "set", "source": "ground",
                                 "values": {"window.balancing_s": -1.0}})
        assert not refused.ok and "window.balancing_s" in (refused.error or "")
        assert refused.values["window.balancing_s"] == 0.1, "a refused set changes nothing"

        unknown = query(ground, {"op": "set", "source": "ground",
                                 "values": {"no.such_parameter": 1}})
        assert not unknown.ok and unknown.error

        malformed = query(ground, b'{"op": "delete"}')
        assert not malformed.ok and malformed.error

        after = query(ground, {"op": "get"})
        assert after.values == done.values, "only the valid set took effect"


@pytest.mark.timeout(60)
def test_controller_holds_the_motors_neutral_when_the_pilot_falls_silent(buses):
    with buses() as (bus, ground):
        status = Collector()
        ground.subscribe(CONTROLLER_STATUS, status)
        with controller_flown(bus, ground) as (flyer, motors):
            fly_armed(flyer, motors)
            # IMU samples go on, pilot commands stop (a radio link lost mid-flight)
            assert wait_until(lambda: bool(status.items)
                              and status.items[-1].failsafe is FailsafeState.PILOT_LOST,
                              step=lambda: flyer.step(pilot=False)), "no pilot-lost failsafe"
            # (the motor and status streams are separate subscriptions: wait, do not race)
            assert wait_until(lambda: all(t == 0.0 for t in motors.items[-1].throttle_norm),
                              step=lambda: flyer.step(pilot=False)), "motors not neutral"


@pytest.mark.timeout(60)
def test_controller_commands_neutral_when_the_imu_falls_silent(buses):
    with buses() as (bus, ground), controller_flown(bus, ground) as (flyer, motors):
        fly_armed(flyer, motors)
        # nothing more is published: the shell's own watchdog loop must act (0.3 s)
        assert wait_until(lambda: not motors.items[-1].armed), "no neutral after IMU loss"
        assert all(t == 0.0 for t in motors.items[-1].throttle_norm)


# --- the driver ---------------------------------------------------------------------------------

def watch_driver(ground: Bus) -> tuple[Collector, Collector]:
    """The driver's sim truth (the thrust each motor really gives) and its heartbeats."""
    truth, beats = Collector(), Collector()
    ground.subscribe(SIM_TRUTH, truth)
    ground.subscribe(HEARTBEAT, beats, service="driver")
    return truth, beats


def _latest_counters(beats: Collector) -> dict[str, int]:
    items: list[Heartbeat] = beats.items
    return items[-1].counters if items else {}


@pytest.mark.timeout(60)
def test_driver_applies_armed_commands_and_neutralises_when_they_stop(buses):
    with buses() as (bus, ground):
        truth, beats = watch_driver(ground)
        motor_pub = ground.publisher(MOTOR_COMMAND)
        config = DriverConfig(vehicle_id=VEHICLE, motor_timeout_s=0.25)
        seq = iter(range(10**6))

        def command() -> None:
            motor_pub.put(MotorCommand(header=Header(source="controller", seq=next(seq),
                                                     stamp_s=0.0),
                                       armed=True, throttle_norm=(0.5, 0.5, 0.5, 0.5, 0.0, 0.0)))

        def thrust() -> float:
            items: list[VehicleTruth] = truth.items
            return sum(items[-1].thrust_n[:4]) if items else 0.0

        with running(driver_service.run, config, bus, ground, "driver"):
            assert wait_until(lambda: thrust() > 0.01, step=command), "armed command not applied"
            assert _latest_counters(beats).get("motor_timeout_samples", 0) == 0
            # Commands stop (a controller killed by SIGKILL): the driver's own watchdog.
            assert wait_until(lambda: thrust() < 1e-3), "motors not neutralised after timeout"
            assert wait_until(lambda: _latest_counters(beats).get("motor_timeout_samples", 0) > 0)


@pytest.mark.timeout(60)
def test_driver_counts_a_malformed_motor_command_and_never_applies_it(buses):
    with buses() as (bus, ground):
        truth, beats = watch_driver(ground)
        hostile = (b'{"header": {"source": "controller", "seq": 0, "stamp_s": 0.0}, '
                   b'"armed": true, "throttle_norm": [7, 7, 7, 7, 7, 7]}')
        with running(driver_service.run, DriverConfig(vehicle_id=VEHICLE), bus, ground,
                     "driver"):
            def attack() -> None:
                ground.put_raw(MOTOR_COMMAND.key(VEHICLE), hostile)

            assert wait_until(
                lambda: _latest_counters(beats).get("motor_command.rejected", 0) > 0,
                step=attack), "the malformed command was not counted"
            seen = truth.items
        assert seen and all(max(t.thrust_n) == 0.0 for t in seen), "a rejected command moved"
