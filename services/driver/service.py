"""The driver service: publishes IMU samples (and sim truth), applies motor commands.

Safety: motors go neutral when no valid motor command arrived for `motor_timeout_s`, when a
command says disarmed, and when the service exits for any reason (the `finally` below).
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from schemas.common import Header
from schemas.health import ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.topics import HEARTBEAT, IMU, MOTOR_COMMAND, SIM_TRUTH
from schemas.truth import VehicleTruth
from services.common.bus import CONTROL_DEPTH, Bus
from services.common.runtime import (
    DeadlineLoop,
    SequenceCounter,
    ServiceRuntime,
    WaitTimeout,
    wait_until_seen,
)
from services.common.stream_follow import Advance, StreamBounds, StreamFollower
from services.driver.backend import DriverBackend
from services.driver.config import ClockMode, DriverConfig

log = logging.getLogger("driver")
NEUTRAL = np.zeros(6)
MOTOR_MAX_RATE_HZ = 2100.0
"""The fastest a controller publishes: a step per IMU sample (<= 1000 Hz) and per pilot command
event (<= 1000 Hz), and a neutral command per 20 ms watchdog tick while the IMU is lost."""


class LockstepGiveUp(RuntimeError):
    pass


def make_backend(config: DriverConfig) -> DriverBackend:
    if config.backend == "sim":
        from services.driver.sim_backend import SimBackend

        return SimBackend(config)
    from services.driver.hardware.backend import HardwareBackend  # BNO055 + PCA9685 over I2C

    return HardwareBackend(config)


class MotorInbox:
    """Latest motor command plus the condition lockstep waits on.

    Only the controller it is bound to is obeyed: a source named in `MOTOR_COMMAND.
    allowed_sources`, and of those the first session heard. Another session is counted and
    ignored while the bound one is alive (heard within `rebind_after_s`); once it has been silent
    that long (a controller restart; the motors went neutral on the timeout meanwhile) another
    session is bound, but only from a disarmed command: a starting controller always begins
    disarmed, so a session that joins with thrust (a second controller, or one that waited for a
    stall of the real one) is never bound. Within the session the commands are followed by a
    `StreamFollower` (`services.common.stream_follow`): sequence numbers increase (an equal one is
    the lockstep re-send of the same answer, taken again) and may not jump further than the
    arrival time elapsed allows (`motor_seq_jump`), and a stamp is the IMU stamp the command
    answers, so it may not run ahead of the newest sample this driver published itself
    (`own_stamp_s`, by more than `rebind_after_s`: `motor_stamp_ahead`). A refused command is
    never the new reference, so a forged one in the controller's session cannot lock the real
    controller out: its next command is obeyed.
    """

    def __init__(self, rebind_after_s: float = 0.25,
                 counters: dict[str, int] | None = None) -> None:
        self._cond = threading.Condition()
        self.command: MotorCommand | None = None
        self.arrival_s = 0.0
        self.rebind_after_s = rebind_after_s
        self.bound: tuple[str, str] | None = None
        self.own_stamp_s: float | None = None
        """The newest IMU stamp this driver published (None: not checked, as in unit tests)."""
        self._bounds = StreamBounds(max_rate_hz=MOTOR_MAX_RATE_HZ, clock_bounds=False,
                                    own_clock_tolerance_s=rebind_after_s,
                                    resync_after_s=rebind_after_s)
        self._follower: StreamFollower | None = None
        self.counters = counters if counters is not None else {}
        for name in ("motor_not_allowed", "motor_foreign", "motor_seq_backwards",
                     "motor_rebinds", "motor_seq_jump", "motor_stamp_ahead", "motor_resyncs",
                     "motor_stamp_backwards", "motor_duplicate"):
            self.counters.setdefault(name, 0)

    def on_message(self, message: MotorCommand, _key: str) -> None:
        h = message.header
        now = time.monotonic()
        with self._cond:
            if h.source not in (MOTOR_COMMAND.allowed_sources or ()):
                self.counters["motor_not_allowed"] += 1
                return
            ident = (h.source, h.session)
            if ident != self.bound or self._follower is None:
                if self.bound is not None and (now - self.arrival_s <= self.rebind_after_s
                                               or message.armed):
                    self.counters["motor_foreign"] += 1
                    return
                if self.bound is not None:
                    self.counters["motor_rebinds"] += 1
                    log.warning("motor commands now from %s session %s", h.source, h.session)
                self.bound = ident
                self._follower = StreamFollower(self._bounds, h.seq, h.stamp_s, now)
            else:
                advance = self._follower.check(h.seq, h.stamp_s, now, self.own_stamp_s)
                if advance is Advance.RESYNC:
                    self.counters["motor_resyncs"] += 1
                    log.warning("motor commands of session %s followed again from seq %d",
                                h.session, h.seq)
                elif advance is Advance.SEQ_JUMP or advance is Advance.STAMP_AHEAD:
                    self.counters[f"motor_{advance.value}"] += 1
                    return
                elif advance is Advance.DUPLICATE and message != self.command:
                    self.counters["motor_duplicate"] += 1  # the same seq with other content
                    return
                elif not advance.accepted and advance is not Advance.DUPLICATE:
                    self.counters[f"motor_{advance.value}"] += 1  # seq or stamp backwards
                    return
                # DUPLICATE of the same command: the lockstep re-send of that answer, taken again
            self.command = message
            self.arrival_s = now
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


def run(config: DriverConfig, bus: Bus, runtime: ServiceRuntime,
        backend: DriverBackend | None = None) -> int:
    backend = backend if backend is not None else make_backend(config)
    # Hardware: no truth; a sample only when the IMU read succeeded; its counters (I2C errors,
    # calibration state) in the heartbeat, DEGRADED while a device does not answer.
    has_truth = backend.has_truth
    runtime.counter_sources.append(backend.counters)
    inbox = MotorInbox(config.motor_timeout_s, runtime.counters)
    bus.subscribe(MOTOR_COMMAND, inbox.on_message, depth=CONTROL_DEPTH,  # the bound session's
                  follow=lambda: None if inbox.bound is None else inbox.bound[1])  # own lane
    imu_pub = bus.publisher(IMU)
    truth_pub = bus.publisher(SIM_TRUTH) if config.publish_truth and has_truth else None
    imu_seq, truth_seq = SequenceCounter(), SequenceCounter()
    runtime.stamp_source = lambda: backend.time_s
    counters = runtime.counters
    counters.update(motor_timeout_samples=0, lockstep_retries=0, overruns=0, samples=0)
    # Safety: whatever the bus delivers, only the bound controller's commands reach apply().
    runtime.start()
    runtime.set_state(ServiceState.RUNNING)

    last_sent: list[ImuSample | VehicleTruth] = []

    def publish_sample() -> float:
        stamp = backend.time_s
        inbox.own_stamp_s = stamp  # no answer to a sample may be stamped after it
        if not backend.sample_ok:
            fault = backend.fault
            if (runtime.state is ServiceState.DEGRADED) != (fault is not None):
                runtime.set_state(ServiceState.DEGRADED if fault else ServiceState.RUNNING)
            return stamp
        if runtime.state is ServiceState.DEGRADED:
            runtime.set_state(ServiceState.RUNNING)
        reading = backend.imu_reading()
        sent: list[ImuSample | VehicleTruth] = [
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
