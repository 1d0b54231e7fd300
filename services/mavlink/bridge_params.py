"""The bridge's own MAVLink parameters (ArduPilot's names), listed after the controller's.

Pure. These are the bridge's, not the controller's: how RC_CHANNELS_OVERRIDE channels map to
sticks (RCMAP_*, RCn_MIN/TRIM/MAX/DZ for n = 1..8), how long an override and a silent ground
station are trusted (RC_OVERRIDE_TIME, FS_GCS_TIMEOUT), the stream rates (SR0_*, the same
rates SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM change), and read-only facts a ground
station looks for: SYSID_THISMAV, ARMING_CHECK (1: every check is on, and none can be turned
off here, so MAVProxy's "Arming checks disabled" would be false) and SIGNING_REQ (1 when MAVLink 2
signing is required). A set lasts for the bridge's run (defaults come from its config).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from services.mavlink.rates import STREAMS, RateError, Rates
from services.mavlink.sticks import RcChannel, RcMap

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
RC_PARAM_CHANNELS = 8
"""RC1..RC8 are offered (RCMAP_* may pick any of them): what MAVProxy's and Mission Planner's
joysticks send."""


@dataclass(frozen=True)
class BridgeParamSpec:
    short_name: str
    param_type: int
    lower: float
    upper: float
    read_only: str | None = None
    """Why it cannot be set, or None."""


def _specs() -> tuple[BridgeParamSpec, ...]:
    i32, f32 = MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32
    out = [
        BridgeParamSpec("SYSID_THISMAV", i32, 1, 254, "set it with --vehicle ID=SYSID"),
        BridgeParamSpec("ARMING_CHECK", i32, 1, 1, "arming checks cannot be turned off"),
        BridgeParamSpec("SIGNING_REQ", i32, 0, 1, "set by the bridge's signing key"),
        BridgeParamSpec("FS_GCS_TIMEOUT", f32, 1.0, 10.0),
        BridgeParamSpec("RC_OVERRIDE_TIME", f32, 0.2, 3.0),
        BridgeParamSpec("RCMAP_ROLL", i32, 1, RC_PARAM_CHANNELS),
        BridgeParamSpec("RCMAP_PITCH", i32, 1, RC_PARAM_CHANNELS),
        BridgeParamSpec("RCMAP_THROTTLE", i32, 1, RC_PARAM_CHANNELS),
        BridgeParamSpec("RCMAP_YAW", i32, 1, RC_PARAM_CHANNELS),
    ]
    for n in range(1, RC_PARAM_CHANNELS + 1):
        out += [BridgeParamSpec(f"RC{n}_MIN", i32, 800, 2200),
                BridgeParamSpec(f"RC{n}_TRIM", i32, 800, 2200),
                BridgeParamSpec(f"RC{n}_MAX", i32, 800, 2200),
                BridgeParamSpec(f"RC{n}_DZ", i32, 0, 200)]
    out += [BridgeParamSpec(name, f32, 0.0, 50.0) for name, _ in STREAMS.values()]
    return tuple(out)


SPECS = _specs()
BY_NAME = {s.short_name: s for s in SPECS}
_STREAM_BY_PARAM = {name: stream for stream, (name, _) in STREAMS.items()}
_RC_FIELD = {"MIN": "min_us", "TRIM": "trim_us", "MAX": "max_us", "DZ": "dz_us"}


@dataclass
class BridgeParams:
    """The live values; `rates` is the same object the link streams with."""

    system_id: int
    rcmap: RcMap
    rc_override_time_s: float
    gcs_timeout_s: float
    signing_required: bool
    rates: Rates

    def value(self, name: str) -> float:
        if name == "SYSID_THISMAV":
            return float(self.system_id)
        if name == "ARMING_CHECK":
            return 1.0
        if name == "SIGNING_REQ":
            return float(self.signing_required)
        if name == "FS_GCS_TIMEOUT":
            return self.gcs_timeout_s
        if name == "RC_OVERRIDE_TIME":
            return self.rc_override_time_s
        if name.startswith("RCMAP_"):
            return float(getattr(self.rcmap, name[6:].lower()))
        if name in _STREAM_BY_PARAM:
            return self.rates.stream_rate_hz(_STREAM_BY_PARAM[name])
        channel, _, part = name[2:].partition("_")
        return float(getattr(self.rcmap.channels[int(channel) - 1], _RC_FIELD[part]))

    def set(self, name: str, value: float) -> str | None:
        """Set one value; returns why it was refused, or None (then `value(name)` is new)."""
        spec = BY_NAME[name]
        if not math.isfinite(value):
            return f"{name}: {value} is not a finite number"
        if spec.read_only is not None:
            if value == self.value(name):
                return None
            return f"{name} is read-only: {spec.read_only}"
        if not spec.lower <= value <= spec.upper:
            return f"{name}: {value:g} out of range [{spec.lower:g}, {spec.upper:g}]"
        if spec.param_type == MAV_PARAM_TYPE_INT32 and value != int(value):
            return f"{name}: a whole number"
        if name == "FS_GCS_TIMEOUT":
            self.gcs_timeout_s = float(value)
        elif name == "RC_OVERRIDE_TIME":
            self.rc_override_time_s = float(value)
        elif name in _STREAM_BY_PARAM:
            try:
                self.rates.request_stream(_STREAM_BY_PARAM[name], float(value), value > 0)
            except RateError as exc:
                return str(exc)
        else:
            rcmap = self._rcmap_with(name, int(value))
            reason = rcmap.check()
            if reason is not None:
                return reason
            self.rcmap = rcmap
        return None

    def _rcmap_with(self, name: str, value: int) -> RcMap:
        if name.startswith("RCMAP_"):
            return replace(self.rcmap, **{name[6:].lower(): value})
        channel, _, part = name[2:].partition("_")
        channels = list(self.rcmap.channels)
        i = int(channel) - 1
        channels[i] = replace(channels[i], **{_RC_FIELD[part]: value})
        return replace(self.rcmap, channels=tuple(channels))


def default_rcmap(roll: int = 1, pitch: int = 2, throttle: int = 3, yaw: int = 4,
                  dz_us: int = 0) -> RcMap:
    channel = RcChannel(dz_us=dz_us)
    return RcMap(roll, pitch, throttle, yaw, tuple(channel for _ in range(18)))
