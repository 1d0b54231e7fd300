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

from services.pilot.inputs import Sticks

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


def to_raw_sticks(message: ManualControl, z_centre_500: bool = False) -> Sticks:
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
    return Sticks(
        surge_norm=0.0 if x is None else x / AXIS_FULL,
        sway_norm=0.0 if y is None else y / AXIS_FULL,
        heave_norm=heave,
        yaw_norm=0.0 if r is None else r / AXIS_FULL,
    )


# --- RC_CHANNELS_OVERRIDE (ArduPilot's conventions) -------------------------------------------
# common.xml: chan1..chan8 UINT16_MAX = "ignore this field" (keep what it was), 0 = "release this
# channel back to the RC radio"; chan9..chan18 0 or UINT16_MAX = ignore, UINT16_MAX - 1 = release.
# This vehicle has no RC radio behind the override, so a released channel reads its trim
# (centred). ArduPilot takes PWM 800-2200 as a valid pulse; anything else is a garbled packet.
UINT16_MAX = 0xFFFF
RC_CHANNELS = 18
PWM_VALID_US = (800, 2200)


@dataclass(frozen=True)
class RcChannel:
    """One channel's calibration, as ArduPilot's RCn_MIN, RCn_TRIM, RCn_MAX and RCn_DZ (us)."""

    min_us: int = 1100
    trim_us: int = 1500
    max_us: int = 1900
    dz_us: int = 0

    def norm(self, pwm_us: int) -> float:
        """-1..1 around the trim, 0 inside the deadzone (ArduPilot scales each side on its own
        span and starts each side at the deadzone's edge)."""
        pwm = min(max(pwm_us, self.min_us), self.max_us)
        if pwm >= self.trim_us + self.dz_us:
            span = self.max_us - self.trim_us - self.dz_us
            return 0.0 if span <= 0 else (pwm - self.trim_us - self.dz_us) / span
        if pwm <= self.trim_us - self.dz_us:
            span = self.trim_us - self.dz_us - self.min_us
            return 0.0 if span <= 0 else (pwm - self.trim_us + self.dz_us) / span
        return 0.0


@dataclass(frozen=True)
class RcMap:
    """Which channel (1-based) carries which stick: ArduPilot's RCMAP_ROLL, _PITCH, _THROTTLE,
    _YAW (defaults 1, 2, 3, 4). Roll is sway, pitch is surge (ArduPilot: a pitch stick pushed
    forward gives a PWM below trim), throttle is heave, yaw is yaw right for a PWM above trim."""

    roll: int = 1
    pitch: int = 2
    throttle: int = 3
    yaw: int = 4
    channels: tuple[RcChannel, ...] = tuple(RcChannel() for _ in range(RC_CHANNELS))

    def check(self) -> str | None:
        picked = (self.roll, self.pitch, self.throttle, self.yaw)
        if not all(1 <= c <= RC_CHANNELS for c in picked):
            return f"RCMAP channels {picked}: each 1-{RC_CHANNELS}"
        if len(set(picked)) != 4:
            return f"RCMAP channels {picked}: four different channels"
        for i, ch in enumerate(self.channels, 1):
            if not ch.min_us < ch.trim_us < ch.max_us or ch.dz_us < 0:
                return f"RC{i}: need MIN < TRIM < MAX and DZ >= 0"
        return None


def merge_override(previous: tuple[int | None, ...],
                   channels: tuple[int, ...]) -> tuple[int | None, ...]:
    """The override state after one RC_CHANNELS_OVERRIDE: per channel a PWM, or None (released:
    reads trim). `channels` holds the message's chan1..chan18 (fewer from MAVLink 1 senders)."""
    state = list(previous) + [None] * (RC_CHANNELS - len(previous))
    for i, value in enumerate(channels[:RC_CHANNELS]):
        low = i < 8
        if value == UINT16_MAX or (not low and value == 0):
            continue  # ignore: keep the channel as it was
        if (low and value == 0) or (not low and value == UINT16_MAX - 1):
            state[i] = None  # released
            continue
        if not PWM_VALID_US[0] <= value <= PWM_VALID_US[1]:
            raise ManualControlError(f"RC_CHANNELS_OVERRIDE chan{i + 1}={value} is not a PWM "
                                     f"in [{PWM_VALID_US[0]}, {PWM_VALID_US[1]}] us")
        state[i] = value
    return tuple(state)


def override_sticks(state: tuple[int | None, ...], rcmap: RcMap) -> Sticks:
    """The raw sticks an override state means. The throttle's trim is neutral heave under both
    identities (a blimp floats: up above the trim, down below); the copter identity differs
    only in arming with the throttle stick down (see link.py)."""

    def axis(channel: int) -> float:
        pwm = state[channel - 1] if channel - 1 < len(state) else None
        cal = rcmap.channels[channel - 1]
        return 0.0 if pwm is None else cal.norm(pwm)

    return Sticks(surge_norm=-axis(rcmap.pitch), sway_norm=axis(rcmap.roll),
                     heave_norm=axis(rcmap.throttle), yaw_norm=axis(rcmap.yaw))
