"""Field types and the header shared by every message that leaves a process."""

from __future__ import annotations

import enum
import math
import secrets
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from schemas.flight_modes import FLIGHT_MODE_TABLE

SCHEMA_VERSION = 2
"""Bumped on any incompatible change; decoders reject other versions (2: the vehicle state is
arming, flight mode and failsafe cause apart; DISARMED and FAILSAFE are no longer modes)."""

Finite = Annotated[float, Field(allow_inf_nan=False)]
Norm = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]
"""A normalised stick or actuator value in [-1, 1]."""
UnitInterval = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]


def _unit_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"quaternion must have unit norm (got {norm:.6f})")
    return q


Quaternion = Annotated[
    tuple[Finite, Finite, Finite, Finite], AfterValidator(_unit_quaternion)
]
"""Attitude quaternion (w, x, y, z), body FRD to world NED, unit norm within 1e-3."""

VehicleId = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,31}$")]
"""Vehicle id: a single key-expression chunk, lower case, so `blimp/<id>/...` stays canonical."""

ServiceName = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_-]{0,31}$")]

SessionId = Annotated[str, Field(pattern=r"^[0-9a-f]{16}$")]
"""A producer's run: 16 hex digits drawn when the process starts, so a restarted driver or a
second pilot with the same service name is told apart at its first message."""

PROCESS_SESSION: str = secrets.token_hex(8)
"""This process's session id (the default of every Header it makes)."""


def _process_session() -> str:
    return PROCESS_SESSION


class Frozen(BaseModel):
    """Base of every message: immutable, unknown fields rejected, NaN/inf rejected."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Header(Frozen):
    """Envelope carried by every message."""

    schema_version: Annotated[int, Field(ge=1, description="Message schema version.")] = (
        SCHEMA_VERSION
    )
    source: ServiceName = Field(description="Service that produced the message.")
    session: SessionId = Field(
        default_factory=_process_session,
        description="The producing process's run id; required on the wire (see schemas.codec).",
    )
    seq: Annotated[int, Field(ge=0, lt=2**63, description="Per-source, per-topic sequence number.")]
    stamp_s: NonNegative = Field(
        description="Sample time, s, on the producer's clock: the vehicle clock (IMU sample time) "
        "for vehicle messages, the ground station's monotonic clock for pilot input."
    )


Mode = enum.StrEnum(  # type: ignore[misc]
    "Mode", [(row.name, row.wire) for row in FLIGHT_MODE_TABLE], module=__name__
)
Mode.__doc__ = """Flight mode: one member per row of schemas.flight_modes.FLIGHT_MODE_TABLE.

Not the arming state nor the failsafe: those are ArmingState and FailsafeState."""


class ArmingState(enum.StrEnum):
    """Whether the motors may turn at all (PX4's arming_state, ArduPilot's motors->armed())."""

    DISARMED = "disarmed"
    ARMED = "armed"


class WindowPhase(enum.StrEnum):
    """Phase of the preemptive interaction window."""

    IDLE = "idle"
    BALANCING = "balancing"
    STABILISING = "stabilising"


class FailsafeState(enum.StrEnum):
    """The failsafe cause, or OK for none: an armed vehicle in failsafe holds its motors
    neutral (reported armed: a failsafe is an action taken while armed, not a disarm)."""

    OK = "ok"
    PILOT_LOST = "pilot_lost"
    IMU_LOST = "imu_lost"
    SHUTDOWN = "shutdown"
    INTERNAL = "internal"
    """A non-finite or out-of-bounds value between the law and the mixer: that step neutral."""
