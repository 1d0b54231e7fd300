"""The message-to-entity logging map: every message becomes Rerun entities under its own key.

Entity paths mirror the key expressions of `schemas.topics` (the path of a message's entities is
its key, `Topic.key()`, plus a field path), so `blimp/<id>/imu` carries
`blimp/<id>/imu/gyro/omega_z`, `blimp/<id>/controller/status` carries
`blimp/<id>/controller/status/window_phase`, and so on; `ENTITY_TABLE` lists them all. A few
entities are not messages and live beside the keys: the blimp's body pose and geometry
(`blimp/<id>/body/...`), its trail (`blimp/<id>/trail`), what telemetry itself measured
(`blimp/<id>/telemetry/...`) and world-fixed geometry such as target rings (`world/rings/<name>`).

Time: a vehicle message is logged on its own sample stamp, timeline `vehicle_time` (the IMU
clock: sim time or vehicle monotonic time), plus `arrival_time` (ground wall clock when telemetry
received it). Pilot commands are stamped on the ground clock: they are logged on `pilot_time`
(their own stamp) and `arrival_time`, and also on the vehicle's latest `vehicle_time` at arrival
so the sticks line up with the attitude in the default view. Heartbeats and telemetry's own
health rows go on `arrival_time` and the vehicle's latest `vehicle_time`.

Cost: `rr.log` costs ~40-100 us per call, too much for 200 Hz IMU + 200 Hz status of several
vehicles, so `EntityLogger` buffers rows per message stream and sends them as columns
(`send_columns`, one call per entity per flush, whatever the number of rows); states and text
events are sent only when they change; 3D extras (trail, thrust arrows) are throttled.

Frames: world NED (logged as `ViewCoordinates.FRD` at the root: x north, y east, z down), body FRD.
Our quaternions are (w, x, y, z) body to world; Rerun's are (x, y, z, w).
"""

from __future__ import annotations

import math
import time
import weakref
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from dashboards.frames import euler_from_quat, quat_wxyz_to_xyzw
from schemas.common import FailsafeState, Mode, WindowPhase
from schemas.controller import ControllerStatus
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    ROOT,
    SIM_TRUTH,
    Topic,
)
from schemas.truth import VehicleTruth
from services.common.vehicle import (
    MOTOR_NAMES,
    VehicleParams,
    thruster_directions,
    thruster_positions_m,
)

VEHICLE_TIME = "vehicle_time"
"""Duration timeline: the message's own sample stamp on the vehicle clock, s."""
PILOT_TIME = "pilot_time"
"""Duration timeline: a pilot command's own stamp on the ground station's monotonic clock, s."""
ARRIVAL_TIME = "arrival_time"
"""Timestamp timeline: ground wall clock when telemetry received the message."""

WORLD_ROOT = "world"
RINGS_ROOT = f"{WORLD_ROOT}/rings"

# Lane colours of the state timelines (RGBA).
WINDOW_PHASE_COLORS: dict[str, int] = {
    WindowPhase.IDLE.value: 0x9E9E9EFF,
    WindowPhase.BALANCING.value: 0xFFA726FF,
    WindowPhase.STABILISING.value: 0x42A5F5FF,
}
MODE_COLORS: dict[str, int] = {
    Mode.DISARMED.value: 0x757575FF,
    Mode.MANUAL.value: 0xAB47BCFF,
    Mode.ASSIST.value: 0x66BB6AFF,
    Mode.ASSIST_RATE.value: 0x9CCC65FF,
    Mode.ASSIST_TURN.value: 0x29B6F6FF,
    Mode.CONTINUOUS.value: 0x26A69AFF,
    Mode.FAILSAFE.value: 0xEF5350FF,
}
FAILSAFE_COLORS: dict[str, int] = {
    FailsafeState.OK.value: 0x66BB6AFF,
    FailsafeState.PILOT_LOST.value: 0xFFA726FF,
    FailsafeState.IMU_LOST.value: 0xEF5350FF,
    FailsafeState.SHUTDOWN.value: 0x757575FF,
}
ARMED_COLORS: dict[str, int] = {"armed": 0xEF5350FF, "disarmed": 0x757575FF}
SERVICE_STATE_COLORS: dict[str, int] = {
    ServiceState.STARTING.value: 0x42A5F5FF,
    ServiceState.RUNNING.value: 0x66BB6AFF,
    ServiceState.DEGRADED.value: 0xFFA726FF,
    ServiceState.STOPPING.value: 0x757575FF,
}
_AXIS_COLORS = (0xE53935FF, 0x43A047FF, 0x1E88E5FF)
_MOTOR_COLORS = (0xE53935FF, 0xFB8C00FF, 0xFDD835FF, 0x43A047FF, 0x1E88E5FF, 0x8E24AAFF)
_VEHICLE_COLORS = (0x26C6DAFF, 0xFF7043FF, 0x9CCC65FF, 0xAB47BCFF, 0xFFCA28FF, 0x5C6BC0FF)


# --- Paths ---------------------------------------------------------------------------------------

def entity_path(topic: Topic, vehicle_id: str, *parts: str, **fill: str) -> str:
    """`<key expression of topic>/<parts...>`: the entity of one field of one message."""
    return "/".join((topic.key(vehicle_id, **fill), *parts))


def vehicle_path(vehicle_id: str, *parts: str) -> str:
    """An entity beside the keys of one vehicle (body, trail, telemetry)."""
    return "/".join((ROOT, vehicle_id, *parts))


def body_path(vehicle_id: str) -> str:
    """The blimp's body frame: Transform3D body FRD -> world NED, geometry as its children."""
    return vehicle_path(vehicle_id, "body")


def ring_path(name: str) -> str:
    return f"{RINGS_ROOT}/{rr.escape_entity_path_part(name)}"


LOGGED_TOPICS: tuple[Topic, ...] = (
    PILOT_COMMAND, IMU, MOTOR_COMMAND, CONTROLLER_STATUS, SIM_TRUTH, HEARTBEAT,
)
"""The topics with an entity mapping (parameters and presence are not messages to plot)."""

# What each message becomes: (topic, field path under its key, what it is). For the README and
# for tests; the code below is the authority.
ENTITY_TABLE: tuple[tuple[Topic, str, str], ...] = (
    (IMU, "gyro/omega_x|omega_y|omega_z", "Scalars, body rates p q r, rad/s"),
    (IMU, "accel/x|y|z", "Scalars, specific force in body FRD, m/s^2"),
    (IMU, "attitude/roll|pitch|yaw", "Scalars from the fused attitude, rad"),
    (SIM_TRUTH, "attitude/roll|pitch|yaw", "Scalars, true attitude, rad"),
    (SIM_TRUTH, "position/n|e|d", "Scalars, CB position in world NED, m"),
    (SIM_TRUTH, "velocity/u|v|w", "Scalars, CB velocity in body axes, m/s"),
    (SIM_TRUTH, "rate/omega_x|omega_y|omega_z", "Scalars, true body rates, rad/s"),
    (SIM_TRUTH, "thrust/<motor name>", "Scalars, thrust after lag and saturation, N"),
    (CONTROLLER_STATUS, "window_phase|mode|failsafe|armed", "StateChange lanes (on change)"),
    (CONTROLLER_STATUS, "<numeric field name>", "Scalars: pitch_rad, pitch_target_rad, ..."),
    (CONTROLLER_STATUS, "events", "TextLog: mode, failsafe, arming, windows opened"),
    (MOTOR_COMMAND, "<motor name>", "Scalars, normalised command"),
    (MOTOR_COMMAND, "armed", "StateChange (on change)"),
    (PILOT_COMMAND, "surge|sway|heave|yaw|arm|disarm", "Scalars, normalised sticks, buttons 0/1"),
    (PILOT_COMMAND, "mode_request", "StateChange (on change)"),
    (PILOT_COMMAND, "events", "TextLog: button presses, mode requests"),
    (HEARTBEAT, "state", "StateChange of each service (on change)"),
    (HEARTBEAT, "uptime_s | counters/<name>", "Scalars (counter 'a.b' -> counters/a/b)"),
    (HEARTBEAT, "events", "TextLog: service state changes"),
)


# --- Column buffers ------------------------------------------------------------------------------

Times = tuple[tuple[str, float], ...]
"""((timeline, value), ...): duration timelines in s, ARRIVAL_TIME in s since the Unix epoch."""


def _time_columns(timelines: tuple[str, ...], columns: list[list[float]]) -> list[rr.TimeColumn]:
    out = []
    for name, values in zip(timelines, columns, strict=True):
        # Round to whole nanoseconds (a plain cast truncates 2.11 s to 2.109999999 s).
        nanos = np.rint(np.asarray(values, dtype=np.float64) * 1e9).astype(np.int64)
        if name == ARRIVAL_TIME:
            out.append(rr.TimeColumn(name, timestamp=nanos.astype("datetime64[ns]")))
        else:
            out.append(rr.TimeColumn(name, duration=nanos.astype("timedelta64[ns]")))
    return out


@dataclass
class _ScalarStream:
    """Rows of one message stream: the same entities and timelines in every row."""

    entities: tuple[str, ...]
    timelines: tuple[str, ...]
    times: list[list[float]] = field(default_factory=list)
    rows: list[tuple[float, ...]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.times = [[] for _ in self.timelines]

    def append(self, times: Times, values: tuple[float, ...]) -> None:
        for column, (_, value) in zip(self.times, times, strict=True):
            column.append(value)
        self.rows.append(values)

    def flush(self, rec: rr.RecordingStream) -> int:
        if not self.rows:
            return 0
        indexes = _time_columns(self.timelines, self.times)
        values = np.asarray(self.rows, dtype=np.float64)
        descriptor = rr.Scalars.descriptor_scalars()
        for i, entity in enumerate(self.entities):
            column = rr.ComponentColumn(descriptor, rr.components.ScalarBatch(values[:, i]))
            rec.send_columns(entity, indexes=indexes, columns=[column])
        n = len(self.rows)
        self.rows.clear()
        for column in self.times:
            column.clear()
        return n * len(self.entities)


@dataclass
class _EventStream:
    """Sparse rows of one entity (state changes, text events, poses)."""

    timelines: tuple[str, ...]
    times: list[list[float]] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.times = [[] for _ in self.timelines]

    def append(self, times: Times, value: Any) -> None:
        for column, (_, t) in zip(self.times, times, strict=True):
            column.append(t)
        self.values.append(value)

    def take(self) -> tuple[list[rr.TimeColumn], list[Any]] | None:
        if not self.values:
            return None
        indexes = _time_columns(self.timelines, self.times)
        values = list(self.values)
        self.values.clear()
        for column in self.times:
            column.clear()
        return indexes, values


@dataclass
class _VehicleState:
    """What the logger remembers per vehicle: latest stamps, last states, throttles."""

    index: int
    latest_vehicle_time_s: float | None = None
    has_truth: bool = False
    states: dict[str, str] = field(default_factory=dict)
    trail: deque[tuple[float, float, float]] = field(default_factory=lambda: deque(maxlen=600))
    next_trail_s: float = -math.inf
    next_arrows_s: float = -math.inf
    last_window_count: int | None = None
    last_buttons: tuple[bool, bool] = (False, False)
    last_heartbeat_arrival: dict[str, float] = field(default_factory=dict)
    last_heartbeat: dict[str, Heartbeat] = field(default_factory=dict)


@dataclass(frozen=True)
class LoggerOptions:
    """Tuning of EntityLogger; defaults keep up with 200 Hz IMU + 200 Hz status per vehicle."""

    flush_interval_s: float = 0.2
    """Buffered rows are sent at least this often (wall clock); the live view lags by this much."""
    max_rows: int = 400
    """...or when one stream has this many rows."""
    trail_points: int = 600
    trail_period_s: float = 0.2
    """Vehicle time between trail updates (the trail is a whole LineStrips3D per update)."""
    arrows_period_s: float = 0.05
    """Vehicle time between thrust-arrow updates."""
    arrow_length_m: float = 0.15
    """Arrow length of a full-scale motor command."""
    vehicle_params: VehicleParams = field(default_factory=VehicleParams)


# --- The logger ----------------------------------------------------------------------------------

class EntityLogger:
    """Maps messages to entities of one recording, buffering the high-rate series.

    Not thread-safe: call it from one thread (telemetry's worker). `flush()` sends what is
    buffered; `maybe_flush()` does so when the interval has passed; call `flush()` before closing.
    """

    def __init__(self, rec: rr.RecordingStream, options: LoggerOptions | None = None,
                 *, wall_clock: Any = time.time) -> None:
        self.rec = rec
        self.options = options or LoggerOptions()
        self._wall = wall_clock
        self._vehicles: dict[str, _VehicleState] = {}
        self._scalars: dict[tuple[tuple[str, ...], tuple[str, ...]], _ScalarStream] = {}
        self._states: dict[tuple[str, tuple[str, ...]], _EventStream] = {}
        self._texts: dict[tuple[str, tuple[str, ...]], _EventStream] = {}
        self._poses: dict[tuple[str, tuple[str, ...]], _EventStream] = {}
        self._paths: dict[tuple[str, str, str], tuple[str, ...]] = {}
        self._named: set[str] = set()
        self._last_flush = self._wall()
        self.rows_logged = 0
        self.messages_logged = 0
        self._log_world()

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
        if isinstance(message, ImuSample):
            self._imu(vehicle_id, vehicle, message, arrival)
        elif isinstance(message, ControllerStatus):
            self._status(vehicle_id, vehicle, message, arrival)
        elif isinstance(message, MotorCommand):
            self._motors(vehicle_id, vehicle, message, arrival)
        elif isinstance(message, VehicleTruth):
            self._truth(vehicle_id, vehicle, message, arrival)
        elif isinstance(message, PilotCommand):
            self._pilot(vehicle_id, vehicle, message, arrival)
        elif isinstance(message, Heartbeat):
            self._heartbeat(vehicle_id, vehicle, message, arrival)
        else:
            raise TypeError(f"no entity mapping for {type(message).__name__} on {topic.name}")
        self.messages_logged += 1

    def maybe_flush(self, now_s: float | None = None) -> bool:
        now = self._wall() if now_s is None else now_s
        full = any(len(s.rows) >= self.options.max_rows for s in self._scalars.values())
        if full or now - self._last_flush >= self.options.flush_interval_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Send every buffered row."""
        self._last_flush = self._wall()
        for stream in self._scalars.values():
            self.rows_logged += stream.flush(self.rec)
        for (entity, _), stream in self._states.items():
            taken = stream.take()
            if taken:
                indexes, values = taken
                self.rec.send_columns(entity, indexes=indexes, columns=[
                    rr.ComponentColumn(rr.StateChange.descriptor_state(),
                                       rr.components.TextBatch(values))])
        for (entity, _), stream in self._texts.items():
            taken = stream.take()
            if taken:
                indexes, values = taken
                self.rec.send_columns(entity, indexes=indexes, columns=[
                    rr.ComponentColumn(rr.TextLog.descriptor_text(),
                                       rr.components.TextBatch([v[0] for v in values])),
                    rr.ComponentColumn(rr.TextLog.descriptor_level(),
                                       rr.components.TextLogLevelBatch([v[1] for v in values])),
                ])
        for (entity, _), stream in self._poses.items():
            taken = stream.take()
            if taken:
                indexes, values = taken
                quats = rr.components.RotationQuatBatch([v[1] for v in values])
                columns = [rr.ComponentColumn(rr.Transform3D.descriptor_quaternion(), quats)]
                if values[0][0] is not None:  # a stream holds poses either all with or all without
                    columns.append(rr.ComponentColumn(
                        rr.Transform3D.descriptor_translation(),
                        rr.components.Translation3DBatch([v[0] for v in values])))
                self.rec.send_columns(entity, indexes=indexes, columns=columns)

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
            self._scalar(vehicle_id, "telemetry/count", tuple(f"{n}.{k}" for n, k in cells), times,
                         tuple(float(counts[n].get(k, 0)) for n, k in cells),
                         lambda: tuple(vehicle_path(vehicle_id, "telemetry", k, n)
                                       for n, k in cells))
        self._send_now(vehicle_path(vehicle_id, "telemetry", "summary"), times,
                       rr.TextDocument(self._summary(vehicle, rates_hz, counts, arrival,
                                                     stale_after_s), media_type="text/markdown"))
        if names:
            self._send_now(vehicle_path(vehicle_id, "telemetry", "rates"), times,
                           rr.BarChart([rates_hz[n] for n in names]))

    # -- per message ------------------------------------------------------------------------------

    def _imu(self, vid: str, vehicle: _VehicleState, m: ImuSample, arrival: float) -> None:
        times = self._vehicle_times(vehicle, m.header.stamp_s, arrival)
        self._scalar(vid, "imu/gyro", ("omega_x", "omega_y", "omega_z"), times, m.gyro_rad_s,
                     lambda: self._leaves(IMU, vid, "gyro", ("omega_x", "omega_y", "omega_z")),
                     labels=("omega_x (imu) rad/s", "omega_y (imu) rad/s", "omega_z (imu) rad/s"),
                     colors=_AXIS_COLORS)
        self._scalar(vid, "imu/accel", ("x", "y", "z"), times, m.accel_m_s2,
                     lambda: self._leaves(IMU, vid, "accel", ("x", "y", "z")),
                     labels=("accel x m/s^2", "accel y m/s^2", "accel z m/s^2"),
                     colors=_AXIS_COLORS)
        if m.attitude is not None:
            self._scalar(vid, "imu/attitude", ("roll", "pitch", "yaw"), times,
                         euler_from_quat(m.attitude),
                         lambda: self._leaves(IMU, vid, "attitude", ("roll", "pitch", "yaw")),
                         labels=("roll (imu) rad", "pitch (imu) rad", "yaw (imu) rad"),
                         colors=_AXIS_COLORS)
            if not vehicle.has_truth:
                self._pose(vid, times, None, quat_wxyz_to_xyzw(m.attitude))

    def _truth(self, vid: str, vehicle: _VehicleState, m: VehicleTruth, arrival: float) -> None:
        vehicle.has_truth = True
        stamp = m.header.stamp_s
        times = self._vehicle_times(vehicle, stamp, arrival)
        self._scalar(vid, "truth/attitude", ("roll", "pitch", "yaw"), times,
                     (m.roll_rad, m.pitch_rad, m.yaw_rad),
                     lambda: self._leaves(SIM_TRUTH, vid, "attitude", ("roll", "pitch", "yaw")),
                     labels=("roll (truth) rad", "pitch (truth) rad", "yaw (truth) rad"),
                     colors=_AXIS_COLORS)
        self._scalar(vid, "truth/position", ("n", "e", "d"), times, m.position_m,
                     lambda: self._leaves(SIM_TRUTH, vid, "position", ("n", "e", "d")),
                     labels=("north m", "east m", "down m"), colors=_AXIS_COLORS)
        self._scalar(vid, "truth/velocity", ("u", "v", "w"), times, m.velocity_body_m_s,
                     lambda: self._leaves(SIM_TRUTH, vid, "velocity", ("u", "v", "w")),
                     labels=("u m/s", "v m/s", "w m/s"), colors=_AXIS_COLORS)
        rates = ("omega_x", "omega_y", "omega_z")
        self._scalar(vid, "truth/rate", rates, times, m.rate_body_rad_s,
                     lambda: self._leaves(SIM_TRUTH, vid, "rate", rates),
                     labels=("omega_x (truth) rad/s", "omega_y (truth) rad/s",
                             "omega_z (truth) rad/s"), colors=_AXIS_COLORS)
        self._scalar(vid, "truth/thrust", MOTOR_NAMES, times, m.thrust_n,
                     lambda: self._leaves(SIM_TRUTH, vid, "thrust", MOTOR_NAMES),
                     labels=tuple(f"{n} N" for n in MOTOR_NAMES), colors=_MOTOR_COLORS)
        self._pose(vid, times, m.position_m, quat_wxyz_to_xyzw(m.attitude))
        vehicle.trail.append(m.position_m)
        period = self.options.trail_period_s
        if stamp >= vehicle.next_trail_s or stamp < vehicle.next_trail_s - 10 * period:
            vehicle.next_trail_s = stamp + period
            color = _VEHICLE_COLORS[vehicle.index % len(_VEHICLE_COLORS)]
            self._send_now(vehicle_path(vid, "trail"), times,
                           rr.LineStrips3D([list(vehicle.trail)], colors=_rgba([color]),
                                           radii=[0.005]))

    _STATUS_FIELDS = (
        "time_in_window_s", "window_count", "command_surge_norm", "command_yaw_norm", "pitch_rad",
        "pitch_target_rad", "pitch_error_rad", "omega_z_rad_s", "omega_y_rad_s",
        "stabiliser_torque_n_m", "stabiliser_u_n_m", "balance_force_n", "saturated",
    )
    _STATUS_OPTIONAL = ("pilot_age_s", "step_latency_s")

    def _status(self, vid: str, vehicle: _VehicleState, m: ControllerStatus,
                arrival: float) -> None:
        times = self._vehicle_times(vehicle, m.header.stamp_s, arrival)
        fields = self._STATUS_FIELDS
        self._scalar(vid, "status", fields, times, tuple(float(getattr(m, f)) for f in fields),
                     lambda: self._leaves(CONTROLLER_STATUS, vid, None, fields))
        for name in self._STATUS_OPTIONAL:
            value = getattr(m, name)
            if value is not None:
                self._scalar(vid, f"status/{name}", (name,), times, (float(value),),
                             lambda name=name: (entity_path(CONTROLLER_STATUS, vid, name),))
        events = entity_path(CONTROLLER_STATUS, vid, "events")
        for name, value, colors in (
            ("window_phase", m.window_phase.value, WINDOW_PHASE_COLORS),
            ("mode", m.mode.value, MODE_COLORS),
            ("failsafe", m.failsafe.value, FAILSAFE_COLORS),
            ("armed", "armed" if m.armed else "disarmed", ARMED_COLORS),
        ):
            changed, old = self._state(vehicle, entity_path(CONTROLLER_STATUS, vid, name), times,
                                       value, colors)
            if changed and old is not None and name != "window_phase":
                alarming = (name == "failsafe" and value != "ok") or value == "failsafe"
                level = "WARN" if alarming else "INFO"
                self._text(events, times, f"{name}: {old} -> {value}", level)
        if vehicle.last_window_count is not None and m.window_count > vehicle.last_window_count:
            self._text(events, times, f"window {m.window_count} opened (surge "
                       f"{m.command_surge_norm:+.2f}, yaw {m.command_yaw_norm:+.2f})", "DEBUG")
        vehicle.last_window_count = m.window_count

    def _motors(self, vid: str, vehicle: _VehicleState, m: MotorCommand, arrival: float) -> None:
        stamp = m.header.stamp_s
        times = self._vehicle_times(vehicle, stamp, arrival)
        self._scalar(vid, "motors", MOTOR_NAMES, times, m.throttle_norm,
                     lambda: self._leaves(MOTOR_COMMAND, vid, None, MOTOR_NAMES),
                     labels=MOTOR_NAMES, colors=_MOTOR_COLORS)
        self._state(vehicle, entity_path(MOTOR_COMMAND, vid, "armed"), times,
                    "armed" if m.armed else "disarmed", ARMED_COLORS)
        if stamp >= vehicle.next_arrows_s or stamp < vehicle.next_arrows_s - 1.0:
            vehicle.next_arrows_s = stamp + self.options.arrows_period_s
            p = self.options.vehicle_params
            command = np.asarray(m.throttle_norm) if m.armed else np.zeros(6)
            vectors = thruster_directions() * command[:, None] * self.options.arrow_length_m
            self._send_now(vehicle_path(vid, "body", "thrust"), times,
                           rr.Arrows3D(vectors=vectors, origins=thruster_positions_m(p),
                                       colors=_rgba(_MOTOR_COLORS), radii=[0.004]))

    def _pilot(self, vid: str, vehicle: _VehicleState, m: PilotCommand, arrival: float) -> None:
        times = self._ground_times(vehicle, arrival, pilot_stamp_s=m.header.stamp_s)
        names = ("surge", "sway", "heave", "yaw", "arm", "disarm")
        self._scalar(vid, "pilot", names, times,
                     (m.surge_norm, m.sway_norm, m.heave_norm, m.yaw_norm, float(m.arm),
                      float(m.disarm)),
                     lambda: self._leaves(PILOT_COMMAND, vid, None, names),
                     labels=("surge", "sway", "heave", "yaw", "arm button", "disarm button"),
                     colors=(*_AXIS_COLORS, 0x8E24AAFF, 0xEF5350FF, 0x757575FF))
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

    def _heartbeat(self, vid: str, vehicle: _VehicleState, m: Heartbeat, arrival: float) -> None:
        times = self._ground_times(vehicle, arrival)
        svc = m.service
        vehicle.last_heartbeat_arrival[svc] = arrival
        vehicle.last_heartbeat[svc] = m
        counter_names = tuple(sorted(m.counters))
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
            self._log_vehicle_static(vid, vehicle.index)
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

    def _scalar(self, vid: str, group: str, names: tuple[str, ...], times: Times,
                values: Sequence[float], make_paths: Any, labels: Sequence[str] | None = None,
                colors: Sequence[int] | None = None) -> None:
        cache_key = (vid, group, "|".join(names))
        paths = self._paths.get(cache_key)
        if paths is None:
            paths = make_paths()
            self._paths[cache_key] = paths
            for i, path in enumerate(paths):
                if path not in self._named:
                    self._named.add(path)
                    self.rec.log(path, rr.SeriesLines(
                        names=[labels[i] if labels else path.rsplit("/", 1)[-1]],
                        colors=_rgba([colors[i % len(colors)]]) if colors else None), static=True)
        timelines = tuple(name for name, _ in times)
        key = (paths, timelines)
        stream = self._scalars.get(key)
        if stream is None:
            stream = _ScalarStream(paths, timelines)
            self._scalars[key] = stream
        stream.append(times, tuple(values))

    def _state(self, vehicle: _VehicleState, entity: str, times: Times, value: str,
               colors: dict[str, int]) -> tuple[bool, str | None]:
        """Record a state if it changed: (changed, previous state or None the first time)."""
        old = vehicle.states.get(entity)
        if old == value:
            return False, old
        if old is None:
            values = list(colors)
            self.rec.log(entity, rr.StateConfiguration(
                values=values, colors=_rgba([colors[v] for v in values])), static=True)
        vehicle.states[entity] = value
        self._event(self._states, entity, times, value)
        return True, old

    def _text(self, entity: str, times: Times, text: str, level: str) -> None:
        self._event(self._texts, entity, times, (text, level))

    def _pose(self, vid: str, times: Times, translation: Sequence[float] | None,
              quat_xyzw: Sequence[float]) -> None:
        # Attitude-only poses (IMU) and full poses (truth) go to separate streams.
        entity = body_path(vid)
        kind = "pose" if translation is not None else "attitude"
        self._event(self._poses, entity, times,
                    (tuple(translation) if translation is not None else None, tuple(quat_xyzw)),
                    stream_key=(entity, (*(n for n, _ in times), kind)))

    @staticmethod
    def _event(store: dict[tuple[str, tuple[str, ...]], _EventStream], entity: str, times: Times,
               value: Any, stream_key: tuple[str, tuple[str, ...]] | None = None) -> None:
        timelines = tuple(name for name, _ in times)
        key = stream_key or (entity, timelines)
        stream = store.get(key)
        if stream is None:
            stream = _EventStream(timelines)
            store[key] = stream
        stream.append(times, value)

    def _send_now(self, entity: str, times: Times, archetype: Any) -> None:
        """One row, now, with explicit times (low-rate entities: trail, arrows, summaries)."""
        indexes = _time_columns(tuple(n for n, _ in times), [[t] for _, t in times])
        self.rec.send_columns(entity, indexes=indexes, columns=_columns_of(archetype))

    def _summary(self, vehicle: _VehicleState, rates_hz: dict[str, float],
                 counts: dict[str, dict[str, int]], arrival: float, stale_after_s: float) -> str:
        lines = ["| service | state | uptime s | last seen s ago |", "|---|---|---|---|"]
        for svc in sorted(vehicle.last_heartbeat):
            hb = vehicle.last_heartbeat[svc]
            age = arrival - vehicle.last_heartbeat_arrival[svc]
            state = hb.state.value if age <= stale_after_s else f"**STALE** ({hb.state.value})"
            lines.append(f"| {svc} | {state} | {hb.uptime_s:.0f} | {age:.1f} |")
        if not vehicle.last_heartbeat:
            lines.append("| (no heartbeat yet) | | | |")
        lines += ["", "| topic | rate Hz | received | dropped | rejected |",
                  "|---|---|---|---|---|"]
        for name in sorted(set(rates_hz) | set(counts)):
            c = counts.get(name, {})
            lines.append(f"| {name} | {rates_hz.get(name, 0.0):.1f} | {c.get('received', 0)} | "
                         f"{c.get('dropped', 0)} | {c.get('rejected', 0)} |")
        return "\n".join(lines)

    # -- static -----------------------------------------------------------------------------------

    def _log_world(self) -> None:
        self.rec.log("/", rr.ViewCoordinates.FRD, static=True)  # world NED: x north, y east, z down

    def _log_vehicle_static(self, vid: str, index: int) -> None:
        p = self.options.vehicle_params
        color = _VEHICLE_COLORS[index % len(_VEHICLE_COLORS)]
        body = body_path(vid)
        self.rec.log(f"{body}/envelope", rr.Ellipsoids3D(
            half_sizes=[[p.envelope_diameter_m / 2, p.envelope_diameter_m / 2,
                         p.envelope_height_m / 2]],
            colors=_rgba([(color & 0xFFFFFF00) | 0x60]), fill_mode="solid", labels=[vid],
            show_labels=True), static=True)
        half_gondola = p.gondola_height_m / 2
        self.rec.log(f"{body}/gondola", rr.Boxes3D(
            centers=[[0.0, 0.0, p.r2_m - half_gondola]],
            half_sizes=[[p.r3_m + 0.01, p.r3_m + 0.01, half_gondola]],
            colors=_rgba([0x5D4037FF]), fill_mode="solid"), static=True)
        self.rec.log(f"{body}/thrusters", rr.Points3D(
            thruster_positions_m(p), colors=_rgba(_MOTOR_COLORS), radii=[0.008],
            labels=list(MOTOR_NAMES), show_labels=False), static=True)
        axis = p.envelope_diameter_m * 0.6
        self.rec.log(f"{body}/axes", rr.Arrows3D(
            vectors=[[axis, 0, 0], [0, axis, 0], [0, 0, axis]], colors=_rgba(_AXIS_COLORS),
            labels=["forward", "right", "down"], show_labels=False, radii=[0.004]), static=True)


def _rgba(colors: Iterable[int]) -> np.ndarray:
    """0xRRGGBBAA integers as the unambiguous uint32 array Rerun wants."""
    return np.asarray(list(colors), dtype=np.uint32)


def _columns_of(archetype: Any) -> list[rr.ComponentColumn]:
    """One-row component columns of an archetype instance, for send_columns."""
    columns = []
    for batch in archetype.as_component_batches():
        arrow = batch.as_arrow_array()
        columns.append(rr.ComponentColumn(batch.component_descriptor(), batch,
                                          lengths=[len(arrow)]))
    return columns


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


def log_ring(rec: rr.RecordingStream, center_ned_m: Sequence[float], radius_m: float, *,
             normal_ned: Sequence[float] = (1.0, 0.0, 0.0), name: str = "target",
             color: int = 0xFFD600FF, segments: int = 64) -> str:
    """Log a world-fixed target ring (static) at `world/rings/<name>`; returns the entity path.

    `normal_ned` is the direction the ring is flown through (default: north).
    """
    n = np.asarray(normal_ned, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    angles = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    points = (np.asarray(center_ned_m, dtype=float)[None, :]
              + radius_m * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v))
    path = ring_path(name)
    rec.log(path, rr.LineStrips3D([points], colors=_rgba([color]), radii=[0.02], labels=[name]),
            static=True)
    return path
