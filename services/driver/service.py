"""The driver service: publishes IMU samples (and sim truth), applies motor commands.

Safety: motors go neutral when no valid motor command arrived for `motor_timeout_s`, when a
command says disarmed, and when the service exits for any reason (the `finally` below).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np

from schemas.common import Header
from schemas.health import ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.topics import HEARTBEAT, IMU, MOTOR_COMMAND, SIM_TRUTH
from schemas.truth import VehicleTruth
from services.common.bus import CONTROL_DEPTH
from services.common.runtime import (
    DeadlineLoop,
    SequenceCounter,
    ServiceRuntime,
    WaitTimeout,
    wait_until_seen,
)
from services.driver.config import ClockMode, DriverConfig

log = logging.getLogger("driver")
NEUTRAL = np.zeros(6)


class LockstepGiveUp(RuntimeError):
    pass


def make_backend(config: DriverConfig) -> Any:
    if config.backend == "sim":
        from services.driver.sim_backend import SimBackend

        return SimBackend(config)
    from services.driver.hardware.backend import HardwareBackend  # BNO055 + PCA9685 over I2C

    return HardwareBackend(config)


class MotorInbox:
    """Latest motor command plus the condition lockstep waits on."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.command: MotorCommand | None = None
        self.arrival_s = 0.0

    def on_message(self, message: MotorCommand, _key: str) -> None:
        with self._cond:
            self.command = message
            self.arrival_s = time.monotonic()
            self._cond.notify_all()

    def wait_for_stamp(self, stamp_s: float, timeout_s: float, stop: threading.Event) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not stop.is_set():
                if self.command is not None and self.command.header.stamp_s >= stamp_s - 1e-9:
                    return True
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 0.05))
        return False


def run(config: DriverConfig, bus: Any, runtime: ServiceRuntime, backend: Any = None) -> int:
    backend = backend if backend is not None else make_backend(config)
    # Hardware: no truth; a sample only when the IMU read succeeded; its counters (I2C errors,
    # calibration state) in the heartbeat, DEGRADED while a device does not answer.
    has_truth = getattr(backend, "has_truth", True)
    if hasattr(backend, "counters"):
        runtime.counter_sources.append(backend.counters)
    inbox = MotorInbox()
    bus.subscribe(MOTOR_COMMAND, inbox.on_message, depth=CONTROL_DEPTH)
    imu_pub = bus.publisher(IMU)
    truth_pub = bus.publisher(SIM_TRUTH) if config.publish_truth and has_truth else None
    imu_seq, truth_seq = SequenceCounter(), SequenceCounter()
    runtime.stamp_source = lambda: backend.time_s
    counters = runtime.counters
    counters.update(motor_timeout_samples=0, lockstep_retries=0, overruns=0, samples=0)
    runtime.start()
    runtime.set_state(ServiceState.RUNNING)

    last_sent: list[Any] = []

    def publish_sample() -> float:
        stamp = backend.time_s
        if not getattr(backend, "sample_ok", True):
            fault = getattr(backend, "fault", None)
            if (runtime.state is ServiceState.DEGRADED) != (fault is not None):
                runtime.set_state(ServiceState.DEGRADED if fault else ServiceState.RUNNING)
            return stamp
        if runtime.state is ServiceState.DEGRADED:
            runtime.set_state(ServiceState.RUNNING)
        reading = backend.imu_reading()
        sent: list[Any] = [
            ImuSample(
                header=Header(source="driver", seq=imu_seq(), stamp_s=stamp),
                gyro_rad_s=reading.gyro_rad_s,
                accel_m_s2=reading.accel_m_s2,
                attitude=reading.attitude if config.fused_attitude else None,
            )
        ]
        imu_pub.put(sent[0])
        if truth_pub is not None:
            truth = VehicleTruth(
                header=Header(source="driver", seq=truth_seq(), stamp_s=stamp), **backend.truth()
            )
            truth_pub.put(truth)
            sent.append(truth)
        last_sent[:] = sent
        counters["samples"] += 1
        if has_truth and counters["samples"] % max(1, int(5 * config.imu_rate_hz)) == 0:
            t = backend.truth()
            n, e, d = t["position_m"]
            log.info("t=%6.1fs  pos N %+.2f E %+.2f alt %.2f m  yaw %+6.1f deg  pitch %+5.1f deg",
                     stamp, n, e, -d, np.degrees(t["yaw_rad"]), np.degrees(t["pitch_rad"]))
        return stamp

    def republish_last() -> None:
        # The identical messages again (same stamp, same sequence numbers): subscribers answer a
        # repeated stamp again, so a sample lost before the controller subscribed is no deadlock.
        imu_pub.put(last_sent[0])
        if truth_pub is not None:
            truth_pub.put(last_sent[1])

    def current_motors(now_s: float) -> np.ndarray:
        cmd = inbox.command
        if cmd is None or (
            config.clock is ClockMode.REALTIME and now_s - inbox.arrival_s > config.motor_timeout_s
        ):
            if cmd is not None:
                counters["motor_timeout_samples"] += 1
            return NEUTRAL
        if not cmd.armed:
            return NEUTRAL
        return np.asarray(cmd.throttle_norm, dtype=float)

    try:
        if config.wait_for:
            wanted = set(config.wait_for)
            wait_until_seen(
                bus,
                HEARTBEAT,
                lambda seen: seen >= wanted,
                lambda m: m.service,
                config.wait_for_timeout_s,
                runtime.stop,
                f"a heartbeat of each of {', '.join(sorted(wanted))}",
            )
            log.info("services up: %s", ", ".join(sorted(wanted)))
        stamp = publish_sample()
        loop = DeadlineLoop(1.0 / config.imu_rate_hz)
        while not runtime.stop.is_set():
            if config.clock is ClockMode.LOCKSTEP:
                waited = 0.0
                while not inbox.wait_for_stamp(stamp, config.lockstep_timeout_s, runtime.stop):
                    if runtime.stop.is_set():
                        break
                    waited += config.lockstep_timeout_s
                    counters["lockstep_retries"] += 1
                    if waited >= config.lockstep_give_up_s:
                        raise LockstepGiveUp(
                            f"no motor command for t={stamp:.3f}s after {waited:.1f}s; "
                            "is the controller running with the same vehicle id?"
                        )
                    republish_last()
                if runtime.stop.is_set():
                    break
            else:
                if not loop.wait(runtime.stop):
                    break
                counters["overruns"] = loop.overruns
            backend.apply(current_motors(time.monotonic()))
            backend.advance()
            if config.duration_s is not None and backend.time_s >= config.duration_s - 1e-9:
                stamp = publish_sample()
                log.info("duration %.1fs of vehicle time reached", config.duration_s)
                break
            stamp = publish_sample()
        return 0
    except (LockstepGiveUp, WaitTimeout) as exc:
        log.error("%s", exc)
        return 3
    finally:
        backend.apply(NEUTRAL)
        backend.neutral()
        runtime.shutdown()
