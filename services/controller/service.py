"""The controller service: one control step per IMU sample and one at once per pilot command event.

Safety (the README's fault table is the summary):
- A neutral, disarmed MotorCommand when it exits for any reason.
- Pilot loss: FAILSAFE when the pilot's latest command is older than `pilot_timeout_s`, judged at
  every step, and also at the arrival of a command that follows a silence longer than that (so
  a transport that stalled the IMU and the pilot together, e.g. a router restart, cannot skip the
  failsafe). Recovery needs centred sticks.
- IMU loss: the watchdog, on this process's own clock, puts the core in FAILSAFE (IMU_LOST) after
  `imu_timeout_s` without a valid sample, publishes neutral motors and a status every tick while
  it lasts, and a sample that follows a longer gap latches the same failsafe first. Invalid
  samples (foreign, implausible, stale or jumping stamps) are not stepped and do not count as
  the IMU being present; a new IMU session (a driver restart) or a moved clock after a loss
  starts a new time base at its first sample (`services.controller.imu_guard`).
- Who may command: pilot commands from the one pilot session the vehicle armed on
  (`services.controller.pilot_binding`), IMU samples from the one live driver session, and
  parameter sets from an allowed ground identity only; everything else is counted and ignored.
- A stop (`StopCommand` on its own topic, from any of `STOP.allowed_sources`) is honoured
  whoever holds the vehicle: at its arrival (not at the next IMU sample) the motors get a
  neutral, disarmed command and the status says who stopped it; the pilot binding is released.
- An internal fault (a law or the mixer producing a non-finite or out-of-bounds value) makes
  that step neutral and the vehicle failsafe `internal`, counted and logged; no exception from
  the step reaches the IMU handler.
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
from schemas.common import ArmingState, Header, Mode, VehicleId
from schemas.controller import ControllerStatus
from schemas.health import ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.params import ParamReply, ParamRequest
from schemas.pilot import PilotCommand
from schemas.stop import StopCommand
from schemas.topics import (
    CONTROLLER_PARAMS,
    CONTROLLER_STATUS,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    STOP,
)
from services.common.bus import CONTROL_DEPTH, Bus
from services.common.runtime import SequenceCounter, ServiceRuntime
from services.common.timeouts import DOCUMENTED, check_order
from services.common.vehicle import VehicleParams, load_vehicle_params
from services.controller.core import HybridController
from services.controller.imu_guard import ImuGuard, ImuVerdict
from services.controller.modes import DEFAULT_FLIGHT_MODE
from services.controller.params import (
    LEGACY_NAMES,
    SECTIONS,
    ControllerParams,
    apply_param_update,
    controller_timeouts,
    param_values,
)
from services.controller.pilot_binding import PilotBinding, PilotVerdict
from services.controller.step import ControllerStep

log = logging.getLogger("controller")
WATCHDOG_PERIOD_S = 0.02
"""The own-clock watchdog's tick: IMU loss is detected within imu_timeout_s + this."""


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
        DOCUMENTED.imu_timeout_s,
        gt=0,
        le=2.0,
        description="No valid IMU sample for this long: FAILSAFE (IMU_LOST), motors neutral. Also "
        "the largest forward stamp jump taken as continuous, and how long a silent driver "
        "session keeps another session out. Ordered with the other timeouts "
        "(services.common.timeouts).",
    )
    vehicle_file: Path | None = None
    params: dict[str, Any] = Field(default_factory=dict, description="ControllerParams overrides.")


_COUNTERS = (
    "steps", "event_steps", "repeated_samples", "param_sets", "param_refused",
    "lockstep_pilot_waits", "imu_lost_events", "imu_foreign", "imu_implausible",
    "imu_new_sessions", "imu_stale", "imu_discontinuities", "pilot_gaps", "pilot_not_allowed",
    "pilot_foreign", "pilot_duplicate", "pilot_seq_backwards", "pilot_stale", "pilot_takeovers",
    "pilot_takeover_refused", "imu_stamp_ahead", "imu_seq_jump", "pilot_seq_jump",
    "pilot_stamp_ahead", "pilot_resyncs", "stops", "stop_not_allowed", "internal_faults",
    "mode_refused", "status_invalid",
)


class ControllerNode:
    """The service's state, separate from the bus so tests can drive it with a MemoryBus."""

    def __init__(self, config: ControllerConfig, bus: Bus, runtime: ServiceRuntime) -> None:
        vehicle = (
            load_vehicle_params(config.vehicle_file) if config.vehicle_file else VehicleParams()
        )
        params = apply_param_update(ControllerParams(), config.params)
        check_order(controller_timeouts(params, config.imu_timeout_s))
        self.config = config
        self.core = HybridController(vehicle, params, initial_mode=config.initial_mode)
        self.bus, self.runtime = bus, runtime
        self.lock = threading.Lock()
        self.imu: ImuSample | None = None
        self.imu_arrival_s = 0.0
        self.imu_lost = False
        self.pilot: PilotCommand | None = None
        self.pilot_arrival_s = 0.0
        self.last_stamp_s = -1.0
        self.last_motor: MotorCommand | None = None
        self.last_status: ControllerStatus | None = None
        self.motor_pub = bus.publisher(MOTOR_COMMAND)
        self.status_pub = bus.publisher(CONTROLLER_STATUS)
        self.motor_seq, self.status_seq = SequenceCounter(), SequenceCounter()
        self.pilot_cond = threading.Condition(self.lock)
        self.binding = PilotBinding(
            PILOT_COMMAND.allowed_sources or frozenset(), params.safety.pilot_timeout_s,
            check_delay=not config.lockstep)
        self.guard = ImuGuard(IMU.allowed_sources or frozenset(), config.imu_timeout_s,
                              config.imu_timeout_s, clock_bounds=not config.lockstep)
        self._reported: tuple[Any, ...] = ()
        runtime.counters.update(dict.fromkeys(_COUNTERS, 0))
        runtime.stamp_source = lambda: max(self.last_stamp_s, 0.0)

    def _count(self, name: str) -> None:
        self.runtime.counters[name] = self.runtime.counters.get(name, 0) + 1

    # --- IMU ----------------------------------------------------------------------------------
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
            previous_arrival = self.guard.last_arrival_s
            first = self.guard.followed is None
            verdict = self.guard.check(message, arrival)
            if verdict is ImuVerdict.FOREIGN:
                self._count("imu_foreign")
                return
            if verdict is ImuVerdict.IMPLAUSIBLE:
                self._count("imu_implausible")
                return
            if verdict in (ImuVerdict.STALE, ImuVerdict.STAMP_AHEAD, ImuVerdict.SEQ_JUMP):
                self._count(f"imu_{verdict.value}")
                return
            if verdict is ImuVerdict.REPEAT:
                # A repeated sample (lockstep retry): answer again with the same command.
                self._count("repeated_samples")
                if self.last_motor is not None:
                    self.motor_pub.put(self.last_motor)
                return
            if verdict is ImuVerdict.NEW_SESSION and not first:
                self._count("imu_new_sessions")
                log.warning("IMU from a new session %s (driver restarted?): new time base",
                            message.header.session)
                self._declare_imu_lost(arrival, "a new IMU session")
                self.core.reset_time_base()
            elif verdict is ImuVerdict.DISCONTINUITY:
                self._count("imu_discontinuities")
                log.warning("IMU stamp jumped %.3fs -> %.3fs: new time base",
                            self.last_stamp_s, message.header.stamp_s)
                self._declare_imu_lost(arrival, "an IMU stamp discontinuity")
                self.core.reset_time_base()
            elif (not self.config.lockstep and not self.imu_lost and not first
                  and arrival - previous_arrival > self.config.imu_timeout_s):
                # The watchdog has not ticked yet: the gap is a loss all the same.
                self._declare_imu_lost(arrival, "an IMU gap", since_s=previous_arrival)
            if self.config.lockstep:
                self._wait_for_pilot(message.header.stamp_s)
            if self.imu_lost:
                log.info("IMU back at t=%.2fs", message.header.stamp_s)
            self.imu, self.imu_arrival_s, self.imu_lost = message, arrival, False
            self._step(arrival)

    def _declare_imu_lost(self, now_s: float, why: str, since_s: float | None = None) -> None:
        """FAILSAFE (IMU_LOST) now, with neutral motors and a status (lock held)."""
        if not self.imu_lost:
            self._count("imu_lost_events")
            silent = now_s - (self.imu_arrival_s if since_s is None else since_s)
            log.warning("IMU lost (%s; %.2fs since the last valid sample): motors neutral",
                        why, silent)
        self.imu_lost = True
        t_est = max(self.last_stamp_s, 0.0) + max(now_s - self.imu_arrival_s, 0.0)
        step = self.core.imu_lost(t_est, self.pilot, self._pilot_age_s(t_est, now_s))
        self._publish(step, t_est, self._pilot_age_s(t_est, now_s), None)

    def check_imu_watchdog(self, now_s: float) -> None:
        """No valid IMU sample for imu_timeout_s: FAILSAFE (IMU_LOST), neutral motors, and a
        status every tick while it lasts (the driver may be hung or dead, and a stale attitude
        must not keep the motors running)."""
        if self.config.lockstep or self.imu is None or self.runtime.stop.is_set():
            return
        if now_s - self.imu_arrival_s > self.config.imu_timeout_s:
            self._declare_imu_lost(now_s, "no sample")

    def _wait_for_pilot(self, stamp_s: float) -> None:
        deadline = time.monotonic() + self.config.lockstep_pilot_wait_s
        while self.pilot is None or self.pilot.header.stamp_s < stamp_s - 1e-9:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self.runtime.stop.is_set():
                self._count("lockstep_pilot_waits")
                return
            self.pilot_cond.wait(remaining)

    # --- pilot --------------------------------------------------------------------------------
    def on_pilot(self, message: PilotCommand, _key: str) -> None:
        self.handle_pilot(message, time.monotonic())

    def handle_pilot(self, message: PilotCommand, arrival: float) -> None:
        with self.lock:
            if self.runtime.stop.is_set():
                return
            params = self.core.params
            self.binding.max_delay_s = params.safety.pilot_timeout_s
            verdict = self.binding.check(message, arrival, params.safety.neutral_tolerance_norm)
            if not verdict.accepted:
                self._count(f"pilot_{verdict.value}")
                return
            if verdict is PilotVerdict.TAKEOVER:
                self._count("pilot_takeovers")
                log.warning("pilot takeover: now following %s session %s",
                            message.header.source, message.header.session)
            elif verdict is PilotVerdict.RESYNC:
                self._count("pilot_resyncs")
                log.warning("pilot session %s followed again from seq %d (its commands broke "
                            "the stream bounds for %.2fs)", message.header.session,
                            message.header.seq, arrival - self.pilot_arrival_s)
            previous = self.pilot
            gap = arrival - self.pilot_arrival_s
            if (not self.config.lockstep and previous is not None and not self.imu_lost
                    and self.imu is not None and gap > params.safety.pilot_timeout_s
                    and self.core.motors_live):
                # Nothing heard for longer than the timeout, and no step judged it yet (the IMU
                # may have stalled with it): the failsafe first, then this command.
                self._count("pilot_gaps")
                self._step(arrival, pilot=previous, pilot_age_s=gap)
            self.pilot, self.pilot_arrival_s = message, arrival
            self.pilot_cond.notify_all()
            if self.config.lockstep or self.imu is None or self.imu_lost:
                return
            if arrival - self.imu_arrival_s > self.config.imu_timeout_s:
                return  # no fresh attitude: the IMU watchdog holds the motors neutral
            if previous is None or self.core.is_command_event(previous, message):
                # The paper's "immediately preempt": do not wait for the next IMU sample.
                self._count("event_steps")
                self._step(arrival)

    # --- stop ---------------------------------------------------------------------------------
    def on_stop(self, message: StopCommand, _key: str) -> None:
        self.handle_stop(message, time.monotonic())

    def handle_stop(self, message: StopCommand, arrival: float) -> None:
        """Honour a stop at once, whoever holds the vehicle: neutral and disarmed, published now."""
        h = message.header
        with self.lock:
            if h.source not in (STOP.allowed_sources or ()):
                self._count("stop_not_allowed")
                return
            if self.runtime.stop.is_set():
                return  # the service's own final neutral command follows
            self._count("stops")
            who = f"{h.source} {h.session[:8]}"
            step = self.core.stop(message.action, who, message.reason)
            log.warning("STOP (%s) by %s: %s; motors neutral, disarmed", message.action.value,
                        who, message.reason)
            stamp = max(self.last_stamp_s, 0.0)
            self._publish(step, stamp, self._pilot_age_s(stamp, arrival), arrival)

    # --- the step ------------------------------------------------------------------------------
    def _pilot_age_s(self, stamp_s: float, now_s: float) -> float | None:
        if self.pilot is None:
            return None
        if self.config.lockstep:
            return max(stamp_s - self.pilot.header.stamp_s, 0.0)
        return max(now_s - self.pilot_arrival_s, 0.0)

    def _step(self, input_arrival_s: float, *, pilot: PilotCommand | None = None,
              pilot_age_s: float | None = None) -> None:
        assert self.imu is not None
        stamp = self.imu.header.stamp_s
        if pilot is None:  # the step runs at the input's arrival: the pilot's age then
            pilot, pilot_age_s = self.pilot, self._pilot_age_s(stamp, input_arrival_s)
        step = self.core.step(stamp, self.imu, pilot, pilot_age_s)
        self._publish(step, stamp, pilot_age_s, input_arrival_s)
        # Only now is this sample answered: a failure above leaves it to be stepped on retry.
        self.last_stamp_s = stamp
        self._count("steps")

    def _publish(self, step: ControllerStep, stamp: float, pilot_age_s: float | None,
                 input_arrival_s: float | None) -> None:
        if (step.flight_mode, step.arming, step.failsafe) != self._reported:
            self._reported = (step.flight_mode, step.arming, step.failsafe)
            log.info("t=%.2fs %s, flight mode %s, failsafe %s", stamp, step.arming.value,
                     step.flight_mode.value, step.failsafe.value)
        if step.internal_faults > self.runtime.counters.get("internal_faults", 0):
            self.runtime.counters["internal_faults"] = step.internal_faults
            log.error("internal fault at t=%.2fs (%s): that step neutral, failsafe internal",
                      stamp, self.core.last_fault)
        if step.refused:
            self._count("mode_refused")
            log.warning("t=%.2fs %s", stamp, step.refused)
        if step.armed:
            self.binding.bind()
        else:
            self.binding.release()
        header_m = Header(source="controller", seq=self.motor_seq(), stamp_s=stamp)
        # In failsafe the vehicle is armed and the throttle neutral: the driver holds zero.
        self.last_motor = MotorCommand(
            header=header_m, armed=step.armed, throttle_norm=tuple(step.throttle_norm)
        )
        self.motor_pub.put(self.last_motor)
        latency = None if input_arrival_s is None else time.monotonic() - input_arrival_s
        try:
            self.last_status = ControllerStatus(
                header=Header(source="controller", seq=self.status_seq(), stamp_s=stamp),
                throttle_norm=tuple(step.throttle_norm),
                pilot_age_s=pilot_age_s,
                step_latency_s=latency,
                **step.status_fields(),
            )
        except ValueError as exc:  # the core guards its values; this is the last line of defence
            self._count("status_invalid")
            log.error("status not publishable (%s): motors neutral", str(exc).splitlines()[0])
            self.last_motor = MotorCommand.neutral(
                Header(source="controller", seq=self.motor_seq(), stamp_s=stamp))
            self.motor_pub.put(self.last_motor)
            return
        self.status_pub.put(self.last_status)

    # --- parameters --------------------------------------------------------------------------
    def vehicle_armed(self) -> bool:
        """Armed, for the parameters locked while armed (`safety.*`): the one place the
        parameter path reads the arming state. A failsafe is armed (it resumes flight on
        centred sticks until it disarms), and the vehicle state says so itself."""
        return self.core.arming is ArmingState.ARMED

    def handle_param_query(self, payload: bytes | None) -> bytes:
        if not payload:
            request = ParamRequest(op="get")
        else:
            decoded = decode(ParamRequest, payload, CONTROLLER_PARAMS.max_payload_bytes)
            if isinstance(decoded, DecodeError):
                return self._param_reply(False, decoded.reason)
            request = decoded
        if request.op == "set":
            allowed = CONTROLLER_PARAMS.allowed_sources or frozenset()
            with self.lock:
                if request.source not in allowed:
                    self._count("param_refused")
                    log.warning("parameter set refused: source %r is not one of %s",
                                request.source, ", ".join(sorted(allowed)))
                    return self._param_reply(
                        False, f"parameters may be set only by: {', '.join(sorted(allowed))}")
                try:
                    _strict_check(request.values)
                    new = apply_param_update(self.core.params, request.values,
                                             armed=self.vehicle_armed())
                    check_order(controller_timeouts(new, self.config.imu_timeout_s))
                except ValueError as exc:
                    self._count("param_refused")
                    return self._param_reply(False, str(exc))
                self.core.set_params(new)
                self._count("param_sets")
                log.info("parameters set by %s: %s", request.source, json.dumps(request.values))
        return self._param_reply(True, None)

    def _param_reply(self, ok: bool, error: str | None) -> bytes:
        values = param_values(self.core.params)
        return ParamReply(ok=ok, values=values, error=error).model_dump_json().encode()

    def neutral(self) -> None:
        stamp = max(self.last_stamp_s, 0.0)
        self.motor_pub.put(
            MotorCommand.neutral(Header(source="controller", seq=self.motor_seq(), stamp_s=stamp))
        )


def _strict_check(values: dict[str, Any], prefix: str = "") -> None:
    """No coercion over the wire either: "5" is not a number of seconds, "on" not a boolean.

    Checks each given value's JSON type against its parameter's type (a number for a float, an
    integer for an int, true/false for a bool); names and ranges are apply_param_update's."""
    for key, value in values.items():
        name = LEGACY_NAMES.get(f"{prefix}{key}", f"{prefix}{key}")
        if isinstance(value, dict) and name in SECTIONS:
            _strict_check(value, name + ".")
            continue
        section, _, field = name.partition(".")
        section_info = ControllerParams.model_fields.get(section)
        model = getattr(section_info, "annotation", None)
        info = getattr(model, "model_fields", {}).get(field)
        if info is None:
            continue  # unknown: apply_param_update says so
        wanted = info.annotation
        ok = (
            (wanted is bool and isinstance(value, bool))
            or (wanted is int and isinstance(value, int) and not isinstance(value, bool))
            or (wanted is float and isinstance(value, int | float) and not isinstance(value, bool))
            or wanted not in (bool, int, float)
        )
        if not ok:
            raise ValueError(f"{name}: expected {wanted.__name__}, got {type(value).__name__} "
                             f"{json.dumps(value)}")


def _session_of(followed: tuple[str, str] | None) -> str | None:
    return None if followed is None else followed[1]


def run(config: ControllerConfig, bus: Bus, runtime: ServiceRuntime) -> int:
    node = ControllerNode(config, bus, runtime)
    # Each input's followed session gets its own mailbox lane: no other peer's payloads, junk or
    # a flood, can overwrite the bound pilot's commands or the live driver's samples.
    bus.subscribe(PILOT_COMMAND, node.on_pilot, depth=CONTROL_DEPTH,
                  follow=lambda: _session_of(node.binding.followed))
    bus.subscribe(IMU, node.on_imu, depth=CONTROL_DEPTH,
                  follow=lambda: _session_of(node.guard.followed))
    bus.subscribe(STOP, node.on_stop, depth=CONTROL_DEPTH)
    bus.declare_queryable(CONTROLLER_PARAMS.key(config.vehicle_id), node.handle_param_query,
                          CONTROLLER_PARAMS.max_payload_bytes)
    runtime.start()
    runtime.set_state(ServiceState.RUNNING)
    try:
        while not runtime.stop.wait(WATCHDOG_PERIOD_S):
            with node.lock:
                node.check_imu_watchdog(time.monotonic())
        return 0
    finally:
        runtime.stop.set()  # inputs arriving from now on are ignored
        with node.lock:
            node.neutral()
        runtime.shutdown()
