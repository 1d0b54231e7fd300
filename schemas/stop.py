"""The stop: a command any ground-side service may send, honoured whoever holds the vehicle.

Its own topic (schemas.topics.STOP), apart from the pilot's stream, so the controller acts on it
whatever pilot session it follows, at its arrival (not at the next IMU sample). `disarm` and
`terminate` both make the motors neutral at once and disarm; `terminate` (MAVLink's
DO_FLIGHTTERMINATION) also refuses every arm until the controller restarts, as PX4's flight
termination is latched until a reboot.
"""

from __future__ import annotations

import enum
from typing import Annotated

from pydantic import Field

from schemas.common import Frozen, Header

STOP_REASON_MAX_CHARS = 80


class StopAction(enum.StrEnum):
    DISARM = "disarm"
    TERMINATE = "terminate"


StopReason = Annotated[str, Field(min_length=1, max_length=STOP_REASON_MAX_CHARS,
                                  pattern=r"^[\x20-\x7e]+$")]
"""Short, printable ASCII: it goes into logs and the status as it is."""


class StopCommand(Frozen):
    """Stop the vehicle: motors neutral and disarmed within one control step of its arrival."""

    header: Header
    action: StopAction = Field(description="disarm, or terminate (disarm and refuse re-arming).")
    reason: StopReason = Field(description="Who asked and why, for the log and the status.")
