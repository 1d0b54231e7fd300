"""The one table of key expressions: every key the system uses, with its model, QoS and rate.

No key string literal appears anywhere else; services ask this table for keys.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass

from pydantic import BaseModel

from schemas.common import Frozen
from schemas.controller import ControllerStatus
from schemas.health import Heartbeat
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.params import ParamRequest
from schemas.pilot import PilotCommand
from schemas.stop import StopCommand
from schemas.truth import VehicleTruth

ROOT = "blimp"


class Qos(enum.Enum):
    """QoS family; the bus maps each to zenoh priority, congestion control and express."""

    COMMAND = "command"  # express, high priority, block rather than drop
    STREAM = "stream"  # sensor data the controller reads latest-value
    TELEMETRY = "telemetry"  # droppable under congestion


class Direction(enum.Enum):
    GROUND_TO_VEHICLE = "ground -> vehicle"
    VEHICLE_INTERNAL = "vehicle internal"
    VEHICLE_TO_GROUND = "vehicle -> ground"
    ANY = "any -> ground"


@dataclass(frozen=True)
class Topic:
    """One row of the table. `suffix` may hold `{service}`, filled by `key()`.

    `max_payload_bytes` is checked before any parsing (the largest legitimate message is a few
    hundred bytes; the limits leave room for growth, not for floods). `allowed_sources` names the
    `header.source` values a receiver acts on, for the topics that command something; the
    receiver enforces it (the driver for motors, the controller for pilot, IMU and parameters),
    and the router's access-control rules enforce the same per authenticated identity.
    `mailbox_depth` bounds the receive mailbox of one subscription (newest kept): deep enough
    for an observer (telemetry, a recorder) to ride out a stall of a few seconds of a lockstep
    flight, at most depth x max_payload_bytes of memory; the services that act on the newest
    value (controller, driver) subscribe with a shallow one (services.common.bus.CONTROL_DEPTH).
    """

    name: str
    suffix: str
    model: type[BaseModel]
    qos: Qos
    rate_hz: float | None
    direction: Direction
    publisher: str
    description: str
    max_payload_bytes: int = 4096
    allowed_sources: frozenset[str] | None = None  # None: informational, anyone may publish
    mailbox_depth: int = 1024

    def key(self, vehicle_id: str, **fill: str) -> str:
        """The concrete key expression for one vehicle."""
        suffix = self.suffix.format(**fill) if fill else self.suffix
        return f"{ROOT}/{vehicle_id}/{suffix}"

    def wildcard(self, vehicle_id: str = "*") -> str:
        """A key expression matching this topic for every fill (and, with '*', every vehicle)."""
        return f"{ROOT}/{vehicle_id}/{self.suffix.replace('{service}', '*')}"


PILOT_COMMAND = Topic(
    "pilot_command",
    "pilot/command",
    PilotCommand,
    Qos.COMMAND,
    50.0,
    Direction.GROUND_TO_VEHICLE,
    "pilot",
    "Normalised sticks and buttons; 50 Hz and on change.",
    max_payload_bytes=1024,
    allowed_sources=frozenset({"pilot", "mavlink"}),
)
IMU = Topic(
    "imu",
    "imu",
    ImuSample,
    Qos.STREAM,
    100.0,
    Direction.VEHICLE_INTERNAL,
    "driver",
    "Gyro, accelerometer, fused attitude; its stamp is the vehicle clock.",
    max_payload_bytes=1024,
    allowed_sources=frozenset({"driver"}),
)
MOTOR_COMMAND = Topic(
    "motor_command",
    "motors/command",
    MotorCommand,
    Qos.COMMAND,
    100.0,
    Direction.VEHICLE_INTERNAL,
    "controller",
    "Six normalised motor commands, one per control step.",
    max_payload_bytes=1024,
    allowed_sources=frozenset({"controller"}),
)
CONTROLLER_STATUS = Topic(
    "controller_status",
    "controller/status",
    ControllerStatus,
    Qos.TELEMETRY,
    100.0,
    Direction.VEHICLE_TO_GROUND,
    "controller",
    "Mode, window phase, PID and stabiliser state.",
    max_payload_bytes=4096,
)
STOP = Topic(
    "stop",
    "command/stop",
    StopCommand,
    Qos.COMMAND,
    None,
    Direction.GROUND_TO_VEHICLE,
    "pilot, mavlink, blimp stop",
    "Disarm or terminate now, whoever holds the vehicle; the controller acts at its arrival.",
    max_payload_bytes=1024,
    allowed_sources=frozenset({"pilot", "mavlink", "stop"}),
)
SIM_TRUTH = Topic(
    "sim_truth",
    "sim/truth",
    VehicleTruth,
    Qos.TELEMETRY,
    100.0,
    Direction.VEHICLE_TO_GROUND,
    "driver (sim)",
    "Simulator ground truth.",
    max_payload_bytes=4096,
)
HEARTBEAT = Topic(
    "heartbeat",
    "health/{service}",
    Heartbeat,
    Qos.TELEMETRY,
    1.0,
    Direction.ANY,
    "every service",
    "Service state and counters.",
    max_payload_bytes=16384,
)
CONTROLLER_PARAMS = Topic(
    "controller_params",
    "controller/params",
    ParamRequest,
    Qos.COMMAND,
    None,
    Direction.GROUND_TO_VEHICLE,
    "controller (queryable)",
    "Get/set runtime parameters; reply is a ParamReply.",
    max_payload_bytes=8192,
    allowed_sources=frozenset({"ground"}),
)
PRESENCE = Topic(
    "presence",
    "presence/{service}",
    Frozen,
    Qos.TELEMETRY,
    None,
    Direction.ANY,
    "every service",
    "Zenoh liveliness token per running service.",
)

TOPICS: tuple[Topic, ...] = (
    PILOT_COMMAND,
    STOP,
    IMU,
    MOTOR_COMMAND,
    CONTROLLER_STATUS,
    SIM_TRUTH,
    HEARTBEAT,
    CONTROLLER_PARAMS,
    PRESENCE,
)


KEY_CHUNK = re.compile(r"^[a-z0-9][a-z0-9_-]{0,31}$")
"""A vehicle id or service name as one key chunk: what a wildcard subscription may match."""


def key_matches(pattern: str, key: str) -> bool:
    """`key` is concrete (no wildcard, no empty or odd chunk) and matches `pattern` chunk by
    chunk, where a `*` in the pattern stands for one KEY_CHUNK. Zenoh also delivers a put on
    `blimp/*/pilot/command` to every vehicle's subscriber; this is what refuses it."""
    p, k = pattern.split("/"), key.split("/")
    if len(p) != len(k):
        return False
    for a, b in zip(p, k, strict=True):
        if a == "*":
            if not KEY_CHUNK.fullmatch(b):
                return False
        elif a != b:
            return False
    return True


def topic_for_key(key: str) -> Topic | None:
    """Which table row a concrete key belongs to (for telemetry's wildcard subscription)."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != ROOT:
        return None
    rest = parts[2:]
    for topic in TOPICS:
        pattern = topic.suffix.split("/")
        if len(pattern) == len(rest) and all(
            p == r or (p.startswith("{") and p.endswith("}"))
            for p, r in zip(pattern, rest, strict=True)
        ):
            return topic
    return None


def markdown_table() -> str:
    """The table as Markdown, for the README (kept in sync by a test)."""
    rows = ["| key | direction | model | QoS | rate |", "|---|---|---|---|---|"]
    for t in TOPICS:
        rate = f"{t.rate_hz:g} Hz" if t.rate_hz else "on demand"
        rows.append(
            f"| `{ROOT}/<vehicle_id>/{t.suffix}` | {t.direction.value} | "
            f"`{t.model.__name__}` | {t.qos.value} | {rate} |"
        )
    return "\n".join(rows)
