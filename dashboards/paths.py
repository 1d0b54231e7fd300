"""Entity paths and timelines: every message's entities live under its own key expression.

Entity paths mirror the key expressions of `schemas.topics` (a message's entities are its key,
`Topic.key()`, plus a field path), so `blimp/<id>/imu` carries `blimp/<id>/imu/gyro/omega_z`,
`blimp/<id>/controller/status` carries `blimp/<id>/controller/status/window_phase`, and so on;
`ENTITY_TABLE` lists them all. A few entities are not messages and live beside the keys: the
blimp's body pose and geometry (`blimp/<id>/body/...`), its trail (`blimp/<id>/trail`), what
telemetry itself measured (`blimp/<id>/telemetry/...`) and world-fixed geometry such as target
rings (`world/rings/<name>`).
"""

from __future__ import annotations

import rerun as rr

from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    ROOT,
    SIM_TRUTH,
    STOP,
    Topic,
)

VEHICLE_TIME = "vehicle_time"
"""Duration timeline: the message's own sample stamp on the vehicle clock, s."""
PILOT_TIME = "pilot_time"
"""Duration timeline: a pilot command's own stamp on the ground station's monotonic clock, s."""
ARRIVAL_TIME = "arrival_time"
"""Timestamp timeline: ground wall clock when telemetry received the message."""

WORLD_ROOT = "world"
RINGS_ROOT = f"{WORLD_ROOT}/rings"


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


def health_root(vehicle_id: str) -> str:
    """`blimp/<id>/health`: the parent of every service's heartbeat entities."""
    return HEARTBEAT.key(vehicle_id, service="").rstrip("/")


LOGGED_TOPICS: tuple[Topic, ...] = (
    PILOT_COMMAND, STOP, IMU, MOTOR_COMMAND, CONTROLLER_STATUS, SIM_TRUTH, HEARTBEAT,
)
"""The topics with an entity mapping (parameters and presence are not messages to plot)."""

# What each message becomes: (topic, field path under its key, what it is). For the README and
# for tests; `dashboards.entities` is the authority.
ENTITY_TABLE: tuple[tuple[Topic, str, str], ...] = (
    (IMU, "gyro/omega_x|omega_y|omega_z", "Scalars, body rates p q r, rad/s"),
    (IMU, "accel/x|y|z", "Scalars, specific force in body FRD, m/s^2"),
    (IMU, "attitude/roll|pitch|yaw", "Scalars from the fused attitude, rad"),
    (SIM_TRUTH, "attitude/roll|pitch|yaw", "Scalars, true attitude, rad"),
    (SIM_TRUTH, "position/n|e|d", "Scalars, CB position in world NED, m"),
    (SIM_TRUTH, "velocity/u|v|w", "Scalars, CB velocity in body axes, m/s"),
    (SIM_TRUTH, "rate/omega_x|omega_y|omega_z", "Scalars, true body rates, rad/s"),
    (SIM_TRUTH, "thrust/<motor name>", "Scalars, thrust after lag and saturation, N"),
    (CONTROLLER_STATUS, "<enum field>: window_phase|flight_mode|arming|failsafe",
     "StateChange lanes (on change)"),
    (CONTROLLER_STATUS, "<numeric field name>", "Scalars: every number of ControllerStatus"),
    (CONTROLLER_STATUS, "window_opened", "Points: the pitch at each window opening (marker)"),
    (CONTROLLER_STATUS, "events", "TextLog: flight mode, failsafe, arming, stops, windows"),
    (MOTOR_COMMAND, "<motor name>", "Scalars, normalised command"),
    (MOTOR_COMMAND, "armed", "StateChange (on change)"),
    (PILOT_COMMAND, "surge|sway|heave|yaw|arm|disarm", "Scalars, normalised sticks, buttons 0/1"),
    (PILOT_COMMAND, "mode_request", "StateChange (on change)"),
    (PILOT_COMMAND, "events", "TextLog: button presses, mode requests"),
    (STOP, "events", "TextLog: every stop sent (action, sender, reason)"),
    (HEARTBEAT, "state", "StateChange of each service (on change)"),
    (HEARTBEAT, "uptime_s | counters/<name>", "Scalars (counter 'a.b' -> counters/a/b)"),
    (HEARTBEAT, "events", "TextLog: service state changes"),
)
