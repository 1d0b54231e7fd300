"""MANUAL_CONTROL to the pilot's raw sticks (then the pilot service's own StickMapper).

Pure. MAVLink's MANUAL_CONTROL axes are -1000..1000 and INT16_MAX marks an axis the sender does
not use (common.xml). x: forward +, y: right +, z: thrust, r: yaw. The r sign: common.xml up to
pymavlink 2.4.50 says counter-clockwise is +1000, but QGroundControl, ArduCopter and PX4 send
and read yaw right (clockwise seen from above) as +; mavlink/mavlink PR 2398 (merged Dec 2025)
changed the text to match. This bridge follows what the senders do: r > 0 is yaw right.
z is heave: -1000..1000 with 0 neutral by default, or a 0..1000 throttle with 500 neutral
(QGroundControl's ArduPilot plugins send that: the stick "down" is 0).
"""

from __future__ import annotations

from dataclasses import dataclass

from services.pilot.inputs import RawSticks

INT16_MAX = 32767
AXIS_FULL = 1000


@dataclass(frozen=True)
class ManualControl:
    """The fields of one MANUAL_CONTROL message the bridge uses."""

    target: int
    x: int
    y: int
    z: int
    r: int
    buttons: int = 0


class ManualControlError(ValueError):
    """A MANUAL_CONTROL that must not move the vehicle (the message says why)."""


def _axis(name: str, value: int, lo: int = -AXIS_FULL, hi: int = AXIS_FULL) -> float | None:
    if value == INT16_MAX:
        return None
    if not lo <= value <= hi:
        raise ManualControlError(f"MANUAL_CONTROL.{name}={value} outside [{lo}, {hi}]")
    return float(value)


def to_raw_sticks(message: ManualControl, z_centre_500: bool = False) -> RawSticks:
    """The raw sticks a MANUAL_CONTROL means; unused axes read neutral.

    An axis outside its range is refused as a whole message (a garbled or hostile packet must
    not be clamped into a full deflection).
    """
    x = _axis("x", message.x)
    y = _axis("y", message.y)
    r = _axis("r", message.r)
    if z_centre_500:
        z = _axis("z", message.z, 0, AXIS_FULL)
        heave = 0.0 if z is None else (z - 500.0) / 500.0
    else:
        z = _axis("z", message.z)
        heave = 0.0 if z is None else z / AXIS_FULL
    return RawSticks(
        surge_norm=0.0 if x is None else x / AXIS_FULL,
        sway_norm=0.0 if y is None else y / AXIS_FULL,
        heave_norm=heave,
        yaw_norm=0.0 if r is None else r / AXIS_FULL,
    )
