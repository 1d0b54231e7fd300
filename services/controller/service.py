"""The controller service: one control step per IMU sample and one at once per pilot command event.

Safety: publishes a neutral, disarmed MotorCommand when it exits for any reason, and the pure
controller goes FAILSAFE (motors neutral) when the pilot's commands stop arriving.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from schemas.codec import DecodeError, decode
from schemas.common import Header, Mode, VehicleId
from schemas.controller import ControllerStatus
from schemas.health import ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.params import ParamReply, ParamRequest
from schemas.pilot import PilotCommand
from schemas.topics import CONTROLLER_PARAMS, CONTROLLER_STATUS, IMU, MOTOR_COMMAND, PILOT_COMMAND
from services.common.bus import CONTROL_DEPTH, Bus
from services.common.runtime import SequenceCounter, ServiceRuntime
from services.common.vehicle import VehicleParams, load_vehicle_params
from services.controller.core import HybridController
from services.controller.modes import DEFAULT_FLIGHT_MODE
from services.controller.params import ControllerParams, apply_param_update, param_values

log = logging.getLogger("controller")


class ControllerConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    vehicle_id: VehicleId = "blimp1"
    initial_mode: Mode = DEFAULT_FLIGHT_MODE
    lockstep: bool = Field(False, description="Wait for the pilot's command for each sample.")
    lockstep_pilot_wait_s: float = Field(
        5.0,
        gt=0,
        le=30,
        description="Lockstep: longest wait for the pilot's command of a sample, s; after it the "
        "controller steps with the previous command and counts `lockstep_pilot_waits` (a "
        "flight with any such wait is not the deterministic one: the experiment refuses it).",
    )
    imu_timeout_s: float = Field(
        0.3, gt=0, le=2.0, description="No IMU for this long: motors neutral."
    )
    vehicle_file: Path | None = None
    params: dict[str, Any] = Field(default_factory=dict, description="ControllerParams overrides.")


class ControllerNode:
    """The service's state, separate from the bus so tests can drive it with a MemoryBus."""

    def __init__(self, config: ControllerConfig, bus: Bus, runtime: ServiceRuntime) -> None:
        vehicle = (
            load_vehicle_params(config.vehicle_file) if config.vehicle_file else VehicleParams()
        )
        params = apply_param_update(ControllerParams(), config.params)
        self.config = config
        self.core = HybridController(vehicle, params, initial_mode=config.initial_mode)
        self.bus, self.runtime = bus, runtime
        self.lock = threading.Lock()
        self.imu: ImuSample | None = None
        self.imu_arrival_s = 0.0
        self.pilot: PilotCommand | None = None
        self.pilot_arrival_s = 0.0
        self.last_stamp_s = -1.0
        self.last_motor: MotorCommand | None = None
        self.last_status: ControllerStatus | None = None
        self.motor_pub = bus.publisher(MOTOR_COMMAND)
        self.status_pub = bus.publisher(CONTROLLER_STATUS)
        self.motor_seq, self.status_seq = SequenceCounter(), SequenceCounter()
        self.pilot_cond = threading.Condition(self.lock)
        self._reported: tuple[Any, ...] = ()
        runtime.counters.update(
            steps=0,
            event_steps=0,
            repeated_samples=0,
            param_sets=0,
            param_refused=0,
            lockstep_pilot_waits=0,
        )
        runtime.stamp_source = lambda: max(self.last_stamp_s, 0.0)

    # --- inputs -----------------------------------------------------------------------------
    def on_imu(self, message: ImuSample, _key: str) -> None:
        # On the bus's IMU consumer thread (not zenoh's): lockstep may block here waiting for
        # the pilot's command, which arrives on the pilot subscription's own thread.
        arrival = time.monotonic()
        if self.runtime.stop.is_set():
            return  # after the final neutral command nothing may be published
        self.handle_imu(message, arrival)

    def handle_imu(self, message: ImuSample, arrival: float) -> None:
        with self.lock:
            if self.runtime.stop.is_set():
                return
            stamp = message.header.stamp_s
            if stamp <= self.last_stamp_s + 1e-12:
                # A repeated sample (lockstep retry): answer again with the same command.
                self.runtime.counters["repeated_samples"] += 1
                if self.last_motor is not None:
                    self.motor_pub.put(self.last_motor)
                return
            if self.config.lockstep:
                self._wait_for_pilot(stamp)
            self.imu, self.imu_arrival_s = message, arrival
            self._step(arrival)

    def _wait_for_pilot(self, stamp_s: float) -> None:
        deadline = time.monotonic() + self.config.lockstep_pilot_wait_s
        while self.pilot is None or self.pilot.header.stamp_s < stamp_s - 1e-9:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self.runtime.stop.is_set():
                self.runtime.counters["lockstep_pilot_waits"] += 1
                return
            self.pilot_cond.wait(remaining)

    def on_pilot(self, message: PilotCommand, _key: str) -> None:
        arrival = time.monotonic()
        with self.lock:
            previous = self.pilot
            self.pilot, self.pilot_arrival_s = message, arrival
            self.pilot_cond.notify_all()
            if self.config.lockstep or self.imu is None or self.runtime.stop.is_set():
                return
            if arrival - self.imu_arrival_s > self.config.imu_timeout_s:
                return  # no fresh attitude: the IMU watchdog holds the motors neutral
            if previous is None or self.core.is_command_event(previous, message):
                # The paper's "immediately preempt": do not wait for the next IMU sample.
                self.runtime.counters["event_steps"] += 1
                self._step(arrival)

    # --- the step ------------------------------------------------------------------------------
    def _pilot_age_s(self, stamp_s: float, now_s: float) -> float | None:
        if self.pilot is None:
            return None
        if self.config.lockstep:
            return max(stamp_s - self.pilot.header.stamp_s, 0.0)
        return max(now_s - self.pilot_arrival_s, 0.0)

    def _step(self, input_arrival_s: float) -> None:
        assert self.imu is not None
        stamp = self.imu.header.stamp_s
        now = time.monotonic()
        pilot_age_s = self._pilot_age_s(stamp, now)
        step = self.core.step(stamp, self.imu, self.pilot, pilot_age_s)
        if (step.mode, step.armed, step.failsafe) != self._reported:
            self._reported = (step.mode, step.armed, step.failsafe)
            log.info(
                "t=%.2fs mode %s, %s, failsafe %s",
                stamp,
                step.mode.value,
                "armed" if step.armed else "disarmed",
                step.failsafe.value,
            )
        header_m = Header(source="controller", seq=self.motor_seq(), stamp_s=stamp)
        self.last_motor = MotorCommand(
            header=header_m, armed=step.armed, throttle_norm=tuple(step.throttle_norm)
        )
        self.motor_pub.put(self.last_motor)
        # Only now is this sample answered: a failure above leaves it to be stepped on retry.
        self.last_stamp_s = stamp
        latency = time.monotonic() - input_arrival_s
        self.last_status = ControllerStatus(
            header=Header(source="controller", seq=self.status_seq(), stamp_s=stamp),
            throttle_norm=tuple(step.throttle_norm),
            pilot_age_s=pilot_age_s,
            step_latency_s=latency,
            **step.status_fields(),
        )
        self.status_pub.put(self.last_status)
        self.runtime.counters["steps"] += 1

    # --- parameters --------------------------------------------------------------------------
    def handle_param_query(self, payload: bytes | None) -> bytes:
        if not payload:
            request = ParamRequest(op="get")
        else:
            decoded = decode(ParamRequest, payload)
            if isinstance(decoded, DecodeError):
                return (
                    ParamReply(ok=False, values=self._param_values(), error=decoded.reason)
                    .model_dump_json()
                    .encode()
                )
            request = decoded
        if request.op == "set":
            with self.lock:
                try:
                    new = apply_param_update(self.core.params, request.values)
                except ValueError as exc:
                    self.runtime.counters["param_refused"] += 1
                    return (
                        ParamReply(ok=False, values=self._param_values(), error=str(exc))
                        .model_dump_json()
                        .encode()
                    )
                self.core.set_params(new)
                self.runtime.counters["param_sets"] += 1
                log.info("parameters set: %s", json.dumps(request.values))
        return ParamReply(ok=True, values=self._param_values()).model_dump_json().encode()

    def _param_values(self) -> dict[str, Any]:
        return param_values(self.core.params)

    def check_imu_watchdog(self, now_s: float) -> None:
        """No IMU sample for imu_timeout_s: command neutral motors (the driver may be hung, and a
        stale attitude must not keep the motors running)."""
        if self.config.lockstep or self.last_motor is None or not self.last_motor.armed:
            return
        if now_s - self.imu_arrival_s > self.config.imu_timeout_s:
            log.warning("no IMU sample for %.2fs: motors neutral", now_s - self.imu_arrival_s)
            self.runtime.counters["imu_timeouts"] = self.runtime.counters.get("imu_timeouts", 0) + 1
            self.neutral()
            self.last_motor = None

    def neutral(self) -> None:
        stamp = max(self.last_stamp_s, 0.0)
        self.motor_pub.put(
            MotorCommand.neutral(Header(source="controller", seq=self.motor_seq(), stamp_s=stamp))
        )


def run(config: ControllerConfig, bus: Bus, runtime: ServiceRuntime) -> int:
    node = ControllerNode(config, bus, runtime)
    bus.subscribe(PILOT_COMMAND, node.on_pilot, depth=CONTROL_DEPTH)
    bus.subscribe(IMU, node.on_imu, depth=CONTROL_DEPTH)
    bus.declare_queryable(CONTROLLER_PARAMS.key(config.vehicle_id), node.handle_param_query,
                          CONTROLLER_PARAMS.max_payload_bytes)
    runtime.start()
    runtime.set_state(ServiceState.RUNNING)
    try:
        while not runtime.stop.wait(0.1):
            with node.lock:
                node.check_imu_watchdog(time.monotonic())
        return 0
    finally:
        runtime.stop.set()  # inputs arriving from now on are ignored
        with node.lock:
            node.neutral()
        runtime.shutdown()
