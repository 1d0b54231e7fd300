"""The message-to-entity logging map: every message becomes Rerun entities under its own key.

Paths and timelines are in `dashboards.paths` (entity paths mirror the key expressions),
batching in `dashboards.columns`, colours in `dashboards.colours`, static geometry in
`dashboards.geometry`, and where rows go (file at full rate, live viewers thinned and never
blocking) in `dashboards.sinks`. This module decides what each message becomes.

Time: a vehicle message is logged on its own sample stamp, timeline `vehicle_time` (the IMU
clock: sim time or vehicle monotonic time), plus `arrival_time` (ground wall clock when telemetry
received it). Pilot commands are stamped on the ground clock: they are logged on `pilot_time`
(their own stamp) and `arrival_time`, and also on the vehicle's latest `vehicle_time` at arrival
so the sticks line up with the attitude in the default view. Heartbeats and telemetry's own
health rows go on `arrival_time` and the vehicle's latest `vehicle_time`.

ControllerStatus: its enum fields become state lanes and its numeric fields scalars, both read
from the schema (`dashboards.status_fields`), so a field added to the schema is plotted with no
change here. Each window opening is also a marker (`window_opened` = 1). Telemetry's own health
table is `dashboards.health`.

Our quaternions are (w, x, y, z) body to world; Rerun's are (x, y, z, w).
"""

from __future__ import annotations

import time
import weakref
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from dashboards import geometry
from dashboards.batching import BatchingLogger, LoggerOptions
from dashboards.colours import (
    ARMED_COLORS,
    AXIS_COLORS,
    ENUM_COLORS,
    IMU_AXIS_COLORS,
    MODE_COLORS,
    MOTOR_COLORS,
    SERVICE_STATE_COLORS,
    STATUS_COLORS,
    VEHICLE_COLORS,
    rgba,
)
from dashboards.columns import Times
from dashboards.frames import euler_from_quat, quat_wxyz_to_xyzw
from dashboards.geometry import log_ring
from dashboards.health import health_summary
from dashboards.paths import (
    ARRIVAL_TIME,
    ENTITY_TABLE,
    LOGGED_TOPICS,
    PILOT_TIME,
    RINGS_ROOT,
    VEHICLE_TIME,
    WORLD_ROOT,
    body_path,
    entity_path,
    health_root,
    ring_path,
    vehicle_path,
)
from dashboards.status_fields import (
    STATUS_OPTIONAL_FIELDS,
    STATUS_SCALAR_FIELDS,
    STATUS_STATE_FIELDS,
)
from schemas.controller import ControllerStatus
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.stop import StopCommand
from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    SIM_TRUTH,
    STOP,
    Topic,
)
from schemas.truth import VehicleTruth
from services.common.vehicle import (
    MOTOR_NAMES,
    thruster_directions,
    thruster_positions_m,
)

__all__ = [
    "ARRIVAL_TIME", "ENTITY_TABLE", "LOGGED_TOPICS", "PILOT_TIME", "RINGS_ROOT", "VEHICLE_TIME",
    "WORLD_ROOT", "EntityLogger", "LoggerOptions", "STATUS_SCALAR_FIELDS", "STATUS_STATE_FIELDS",
    "body_path", "entity_path", "health_root", "log_message", "log_ring", "logger_for",
    "ring_path", "vehicle_path",
]


@dataclass
class _VehicleState:
    """What the logger remembers per vehicle: latest stamps, last states, throttles."""

    index: int
    latest_vehicle_time_s: float | None = None
    has_truth: bool = False
    states: dict[str, str] = field(default_factory=dict)
    trail: deque[tuple[float, float, float]] = field(default_factory=lambda: deque(maxlen=600))
    next_trail_s: float = -float("inf")
    next_arrows_s: float = -float("inf")
    last_window_count: int | None = None
    last_stop: str | None = None
    last_buttons: tuple[bool, bool] = (False, False)
    last_heartbeat_arrival: dict[str, float] = field(default_factory=dict)
    last_heartbeat: dict[str, Heartbeat] = field(default_factory=dict)
    last_live_state: dict[str, str] = field(default_factory=dict)
    """Per service, its last state before stopping: what the health panel shows at the end."""


class EntityLogger(BatchingLogger):
    """Maps messages to entities of one recording, buffering the high-rate series.

    `rec` gets every row (the file); `live_rec`, if given, gets the rows thinned to
    `live_period_s` from a queue that never blocks the caller (see `dashboards.sinks`).
    Not thread-safe: call it from one thread (telemetry's worker). `flush()` sends what is
    buffered; `maybe_flush()` does so when the interval has passed; call `flush()` before closing.
    """

    def __init__(self, rec: rr.RecordingStream | None, options: LoggerOptions | None = None,
                 *, wall_clock: Any = time.time, live_rec: rr.RecordingStream | None = None
                 ) -> None:
        super().__init__(rec, options, wall_clock=wall_clock, live_rec=live_rec)
        self._vehicles: dict[str, _VehicleState] = {}
        self._handlers: dict[type, Any] = {  # what each message type becomes
            ImuSample: self._imu, ControllerStatus: self._status, MotorCommand: self._motors,
            VehicleTruth: self._truth, PilotCommand: self._pilot, Heartbeat: self._heartbeat,
            StopCommand: self._stop}
        self.messages_logged = 0
        geometry.log_world(self._log_static)

    # -- public -----------------------------------------------------------------------------------

    @property
    def vehicle_ids(self) -> list[str]:
        return list(self._vehicles)

    def latest_vehicle_time_s(self, vehicle_id: str) -> float | None:
        state = self._vehicles.get(vehicle_id)
        return state.latest_vehicle_time_s if state else None

    def log(self, vehicle_id: str, topic: Topic, message: Any,
            arrival_s: float | None = None) -> None:
        """Map one message of `topic` from `vehicle_id` to entities (buffered)."""
        arrival = self._wall() if arrival_s is None else arrival_s
        vehicle = self._vehicle(vehicle_id)
        handler = self._handlers.get(type(message))
        if handler is None:
            raise TypeError(f"no entity mapping for {type(message).__name__} on {topic.name}")
        handler(vehicle_id, vehicle, message, arrival)
        self.messages_logged += 1

    def log_health(self, vehicle_id: str, rates_hz: dict[str, float],
                   counts: dict[str, dict[str, int]], arrival_s: float | None = None,
                   stale_after_s: float = 3.0) -> None:
        """Telemetry's own view of one vehicle: per-topic receive rates and counts, a summary.

        `counts` is {topic name: {"received": n, "dropped": n, "rejected": n}}.
        """
        arrival = self._wall() if arrival_s is None else arrival_s
        vehicle = self._vehicle(vehicle_id)
        times = self._ground_times(vehicle, arrival)
        names = sorted(rates_hz)
        if names:
            self._scalar(vehicle_id, "telemetry/rate_hz", tuple(names), times,
                         tuple(float(rates_hz[n]) for n in names),
                         lambda: tuple(vehicle_path(vehicle_id, "telemetry", "rate_hz", n)
                                       for n in names))
        kinds = ("dropped", "rejected")
        cells = [(name, kind) for name in sorted(counts) for kind in kinds]
        if cells:
            self._scalar(vehicle_id, "telemetry/count", tuple(f"{n}.{k}" for n, k in cells),
                         times, tuple(float(counts[n].get(k, 0)) for n, k in cells),
                         lambda: tuple(vehicle_path(vehicle_id, "telemetry", k, n)
                                       for n, k in cells))
        self._send_now(vehicle_path(vehicle_id, "telemetry", "summary"), times,
                       rr.TextDocument(health_summary(
                           vehicle.last_heartbeat, vehicle.last_heartbeat_arrival,
                           vehicle.last_live_state, rates_hz, counts, arrival, stale_after_s),
                           media_type="text/markdown"))
        if names:
            self._send_now(vehicle_path(vehicle_id, "telemetry", "rates"), times,
                           rr.BarChart([rates_hz[n] for n in names]))

    # -- per message ------------------------------------------------------------------------------

    def _imu(self, vid: str, vehicle: _VehicleState, m: ImuSample, arrival: float) -> None:
        times = self._vehicle_times(vehicle, m.header.stamp_s, arrival)
        rates = ("omega_x", "omega_y", "omega_z")
        self._scalar(vid, "imu/gyro", rates, times, m.gyro_rad_s,
                     lambda: self._leaves(IMU, vid, "gyro", rates),
                     labels=tuple(f"{r} imu rad/s" for r in rates), colors=IMU_AXIS_COLORS)
        self._scalar(vid, "imu/accel", ("x", "y", "z"), times, m.accel_m_s2,
                     lambda: self._leaves(IMU, vid, "accel", ("x", "y", "z")),
                     labels=("accel x m/s^2", "accel y m/s^2", "accel z m/s^2"),
                     colors=AXIS_COLORS)
        if m.attitude is not None:
            angles = ("roll", "pitch", "yaw")
            self._scalar(vid, "imu/attitude", angles, times, euler_from_quat(m.attitude),
                         lambda: self._leaves(IMU, vid, "attitude", angles),
                         labels=tuple(f"{a} imu rad" for a in angles), colors=IMU_AXIS_COLORS)
            if not vehicle.has_truth:
                self._pose(vid, times, None, quat_wxyz_to_xyzw(m.attitude))

    def _truth(self, vid: str, vehicle: _VehicleState, m: VehicleTruth, arrival: float) -> None:
        vehicle.has_truth = True
        stamp = m.header.stamp_s
        times = self._vehicle_times(vehicle, stamp, arrival)
        angles, rates = ("roll", "pitch", "yaw"), ("omega_x", "omega_y", "omega_z")
        self._scalar(vid, "truth/attitude", angles, times, (m.roll_rad, m.pitch_rad, m.yaw_rad),
                     lambda: self._leaves(SIM_TRUTH, vid, "attitude", angles),
                     labels=tuple(f"{a} truth rad" for a in angles), colors=AXIS_COLORS)
        self._scalar(vid, "truth/position", ("n", "e", "d"), times, m.position_m,
                     lambda: self._leaves(SIM_TRUTH, vid, "position", ("n", "e", "d")),
                     labels=("north m", "east m", "down m"), colors=AXIS_COLORS)
        self._scalar(vid, "truth/velocity", ("u", "v", "w"), times, m.velocity_body_m_s,
                     lambda: self._leaves(SIM_TRUTH, vid, "velocity", ("u", "v", "w")),
                     labels=("u m/s", "v m/s", "w m/s"), colors=AXIS_COLORS)
        self._scalar(vid, "truth/rate", rates, times, m.rate_body_rad_s,
                     lambda: self._leaves(SIM_TRUTH, vid, "rate", rates),
                     labels=tuple(f"{r} truth rad/s" for r in rates), colors=AXIS_COLORS)
        self._scalar(vid, "truth/thrust", MOTOR_NAMES, times, m.thrust_n,
                     lambda: self._leaves(SIM_TRUTH, vid, "thrust", MOTOR_NAMES),
                     labels=tuple(f"{n} N" for n in MOTOR_NAMES), colors=MOTOR_COLORS)
        self._pose(vid, times, m.position_m, quat_wxyz_to_xyzw(m.attitude))
        vehicle.trail.append(m.position_m)
        period = self.options.trail_period_s
        if stamp >= vehicle.next_trail_s or stamp < vehicle.next_trail_s - 10 * period:
            vehicle.next_trail_s = stamp + period
            color = VEHICLE_COLORS[vehicle.index % len(VEHICLE_COLORS)]
            self._send_now(vehicle_path(vid, "trail"), times,
                           rr.LineStrips3D([list(vehicle.trail)], colors=rgba([color]),
                                           radii=[0.005]))

    def _status(self, vid: str, vehicle: _VehicleState, m: ControllerStatus,
                arrival: float) -> None:
        times = self._vehicle_times(vehicle, m.header.stamp_s, arrival)
        fields = STATUS_SCALAR_FIELDS
        self._scalar(vid, "status", fields, times, tuple(float(getattr(m, f)) for f in fields),
                     lambda: self._leaves(CONTROLLER_STATUS, vid, None, fields),
                     colors=STATUS_COLORS)
        for name in STATUS_OPTIONAL_FIELDS:
            value = getattr(m, name)
            if value is not None:
                self._scalar(vid, f"status/{name}", (name,), times, (float(value),),
                             lambda name=name: (entity_path(CONTROLLER_STATUS, vid, name),))
        events = entity_path(CONTROLLER_STATUS, vid, "events")
        lanes = [(name, getattr(m, name).value, ENUM_COLORS.get(name, MODE_COLORS))
                 for name in STATUS_STATE_FIELDS]
        for name, value, colors in lanes:
            changed, old = self._state(vehicle, entity_path(CONTROLLER_STATUS, vid, name), times,
                                       value, colors)
            if changed and old is not None and name != "window_phase":
                alarming = name == "failsafe" and value != "ok"
                self._text(events, times, f"{name}: {old} -> {value}",
                           "WARN" if alarming else "INFO")
        if m.stop is not None and m.stop != vehicle.last_stop:
            self._text(events, times, f"STOP: {m.stop}", "WARN")
        vehicle.last_stop = m.stop
        if vehicle.last_window_count is not None and m.window_count > vehicle.last_window_count:
            self._scalar(vid, "status/window_opened", ("window_opened",), times, (m.pitch_rad,),
                         lambda: (entity_path(CONTROLLER_STATUS, vid, "window_opened"),),
                         labels=("window opened",), colors=(0xFFFFFFFF,), points=True)
            self._text(events, times, f"window {m.window_count} opened (surge "
                       f"{m.command_surge_norm:+.2f}, yaw {m.command_yaw_norm:+.2f})", "DEBUG")
        vehicle.last_window_count = m.window_count

    def _motors(self, vid: str, vehicle: _VehicleState, m: MotorCommand, arrival: float) -> None:
        stamp = m.header.stamp_s
        times = self._vehicle_times(vehicle, stamp, arrival)
        self._scalar(vid, "motors", MOTOR_NAMES, times, m.throttle_norm,
                     lambda: self._leaves(MOTOR_COMMAND, vid, None, MOTOR_NAMES),
                     labels=MOTOR_NAMES, colors=MOTOR_COLORS)
        self._state(vehicle, entity_path(MOTOR_COMMAND, vid, "armed"), times,
                    "armed" if m.armed else "disarmed", ARMED_COLORS)
        if stamp >= vehicle.next_arrows_s or stamp < vehicle.next_arrows_s - 1.0:
            vehicle.next_arrows_s = stamp + self.options.arrows_period_s
            p = self.options.vehicle_params
            command = np.asarray(m.throttle_norm) if m.armed else np.zeros(6)
            vectors = thruster_directions() * command[:, None] * self.options.arrow_length_m
            self._send_now(vehicle_path(vid, "body", "thrust"), times,
                           rr.Arrows3D(vectors=vectors, origins=thruster_positions_m(p),
                                       colors=rgba(MOTOR_COLORS), radii=[0.004]))

    def _pilot(self, vid: str, vehicle: _VehicleState, m: PilotCommand, arrival: float) -> None:
        times = self._ground_times(vehicle, arrival, pilot_stamp_s=m.header.stamp_s)
        names = ("surge", "sway", "heave", "yaw", "arm", "disarm")
        self._scalar(vid, "pilot", names, times,
                     (m.surge_norm, m.sway_norm, m.heave_norm, m.yaw_norm, float(m.arm),
                      float(m.disarm)),
                     lambda: self._leaves(PILOT_COMMAND, vid, None, names),
                     labels=("surge", "sway", "heave", "yaw", "arm button", "disarm button"),
                     colors=(*AXIS_COLORS, 0x8E24AAFF, 0xEF5350FF, 0x757575FF))
        request = m.mode_request.value if m.mode_request is not None else "none"
        changed, _ = self._state(vehicle, entity_path(PILOT_COMMAND, vid, "mode_request"), times,
                                 request, {**MODE_COLORS, "none": 0x424242FF})
        events = entity_path(PILOT_COMMAND, vid, "events")
        if changed and request != "none":
            self._text(events, times, f"mode request: {request}", "INFO")
        for name, now, before in (("arm", m.arm, vehicle.last_buttons[0]),
                                  ("disarm", m.disarm, vehicle.last_buttons[1])):
            if now and not before:
                self._text(events, times, f"{name} pressed", "INFO")
        vehicle.last_buttons = (m.arm, m.disarm)

    def _stop(self, vid: str, vehicle: _VehicleState, m: StopCommand, arrival: float) -> None:
        """A stop sent (by whichever ground station): an event, at its arrival."""
        times = self._ground_times(vehicle, arrival)
        self._text(entity_path(STOP, vid, "events"), times,
                   f"STOP {m.action.value} sent by {m.header.source}: {m.reason}", "WARN")

    def _heartbeat(self, vid: str, vehicle: _VehicleState, m: Heartbeat, arrival: float) -> None:
        times = self._ground_times(vehicle, arrival)
        svc = m.service
        vehicle.last_heartbeat_arrival[svc] = arrival
        vehicle.last_heartbeat[svc] = m
        if m.state is not ServiceState.STOPPING:
            vehicle.last_live_state[svc] = m.state.value
        # At most max_counters names per service: a peer cannot grow the entity tree.
        counter_names = tuple(sorted(m.counters))[: self.options.max_counters]
        leaves = ("uptime_s", *(f"counters/{n}" for n in counter_names))
        values = (m.uptime_s, *(float(m.counters[n]) for n in counter_names))

        def paths() -> tuple[str, ...]:
            base = entity_path(HEARTBEAT, vid, service=svc)
            out = [f"{base}/uptime_s"]
            for n in counter_names:
                out.append("/".join((base, "counters",
                                     *(rr.escape_entity_path_part(p) for p in n.split(".")))))
            return tuple(out)

        self._scalar(vid, f"heartbeat:{svc}", leaves, times, values, paths)
        changed, old = self._state(vehicle, entity_path(HEARTBEAT, vid, "state", service=svc),
                                   times, m.state.value, SERVICE_STATE_COLORS)
        if changed:
            level = "WARN" if m.state in (ServiceState.DEGRADED, ServiceState.STOPPING) else "INFO"
            self._text(entity_path(HEARTBEAT, vid, "events", service=svc), times,
                       f"{svc}: {old or 'seen'} -> {m.state.value}", level)

    # -- helpers ----------------------------------------------------------------------------------

    def _vehicle(self, vid: str) -> _VehicleState:
        vehicle = self._vehicles.get(vid)
        if vehicle is None:
            vehicle = _VehicleState(index=len(self._vehicles),
                                    trail=deque(maxlen=self.options.trail_points))
            self._vehicles[vid] = vehicle
            geometry.log_vehicle(self._log_static, vid, vehicle.index,
                                 self.options.vehicle_params)
        return vehicle

    @staticmethod
    def _vehicle_times(vehicle: _VehicleState, stamp_s: float, arrival: float) -> Times:
        vehicle.latest_vehicle_time_s = stamp_s
        return ((VEHICLE_TIME, stamp_s), (ARRIVAL_TIME, arrival))

    @staticmethod
    def _ground_times(vehicle: _VehicleState, arrival: float,
                      pilot_stamp_s: float | None = None) -> Times:
        times: list[tuple[str, float]] = []
        if pilot_stamp_s is not None:
            times.append((PILOT_TIME, pilot_stamp_s))
        if vehicle.latest_vehicle_time_s is not None:
            times.append((VEHICLE_TIME, vehicle.latest_vehicle_time_s))
        times.append((ARRIVAL_TIME, arrival))
        return tuple(times)

    @staticmethod
    def _leaves(topic: Topic, vid: str, group: str | None, names: Iterable[str]) -> tuple[str, ...]:
        base = entity_path(topic, vid, group) if group else topic.key(vid)
        return tuple(f"{base}/{n}" for n in names)


# --- Module-level API ----------------------------------------------------------------------------

_LOGGERS: weakref.WeakKeyDictionary[rr.RecordingStream, EntityLogger] = weakref.WeakKeyDictionary()


def logger_for(rec: rr.RecordingStream, options: LoggerOptions | None = None) -> EntityLogger:
    """The EntityLogger of a recording (one per recording, created on first use)."""
    logger = _LOGGERS.get(rec)
    if logger is None:
        logger = EntityLogger(rec, options)
        _LOGGERS[rec] = logger
    return logger


def log_message(rec: rr.RecordingStream, vehicle_id: str, topic: Topic, message: Any,
                arrival_s: float | None = None, *, flush: bool = True) -> None:
    """Log one message to `rec` under its key expression (see the module doc for the map).

    With `flush=False` the rows stay buffered until `logger_for(rec).flush()` or the next flush
    interval: the efficient way to log many messages.
    """
    logger = logger_for(rec)
    logger.log(vehicle_id, topic, message, arrival_s)
    if flush:
        logger.flush()
    else:
        logger.maybe_flush()

