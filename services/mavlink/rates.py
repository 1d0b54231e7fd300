"""How often each streamed message goes out, and what a ground station may change about it.

Pure: no socket, no clock; deadlines are on the caller's clock (`now_s`). Two ways to set a
rate, both honoured within `MIN_INTERVAL_S`..`MAX_INTERVAL_S`:
- SET_MESSAGE_INTERVAL / GET_MESSAGE_INTERVAL (QGroundControl's way): one message id;
- REQUEST_DATA_STREAM (Mission Planner's and MAVProxy's way): a group of messages, grouped as
  ArduPilot groups them into its SRn_ streams (EXT_STAT, POSITION, EXTRA1, EXTRA2, EXTRA3).
HEARTBEAT stays at its configured rate (ground stations judge the link by it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

MIN_INTERVAL_S = 0.02
"""50 Hz: the fastest any stream goes (the IMU that feeds ATTITUDE runs at 100 Hz)."""
MAX_INTERVAL_S = 10.0

MSG_HEARTBEAT = 0
MSG_SYS_STATUS = 1
MSG_ATTITUDE = 30
MSG_GLOBAL_POSITION_INT = 33
MSG_LOCAL_POSITION_NED = 32
MSG_VFR_HUD = 74
MSG_BATTERY_STATUS = 147
MSG_HOME_POSITION = 242
MSG_EXTENDED_SYS_STATE = 245
MSG_CURRENT_MODE = 436

DEFAULT_INTERVALS_S: dict[int, float | None] = {
    MSG_SYS_STATUS: 1.0,
    MSG_EXTENDED_SYS_STATE: 1.0,
    MSG_CURRENT_MODE: 1.0,
    MSG_BATTERY_STATUS: 1.0,
    MSG_ATTITUDE: 0.1,
    MSG_VFR_HUD: 0.25,
    MSG_GLOBAL_POSITION_INT: 0.25,
    MSG_LOCAL_POSITION_NED: 0.25,
    MSG_HOME_POSITION: None,  # sent when asked (GET_HOME_POSITION, REQUEST_MESSAGE)
}
"""Streamed messages and their default intervals, s (None: off until asked for)."""

# MAV_DATA_STREAM ids -> the messages in that group (ArduPilot's grouping of its SRn_ streams).
STREAM_EXTENDED_STATUS, STREAM_POSITION, STREAM_EXTRA1, STREAM_EXTRA2, STREAM_EXTRA3 = \
    2, 6, 10, 11, 12
STREAM_ALL = 0
STREAMS: dict[int, tuple[str, tuple[int, ...]]] = {
    STREAM_EXTENDED_STATUS: ("SR0_EXT_STAT", (MSG_SYS_STATUS, MSG_EXTENDED_SYS_STATE,
                                              MSG_CURRENT_MODE)),
    STREAM_POSITION: ("SR0_POSITION", (MSG_GLOBAL_POSITION_INT, MSG_LOCAL_POSITION_NED)),
    STREAM_EXTRA1: ("SR0_EXTRA1", (MSG_ATTITUDE,)),
    STREAM_EXTRA2: ("SR0_EXTRA2", (MSG_VFR_HUD,)),
    STREAM_EXTRA3: ("SR0_EXTRA3", (MSG_BATTERY_STATUS,)),
}


class RateError(ValueError):
    """A rate request that cannot be honoured (the message says why, in one line)."""


@dataclass
class Rates:
    intervals_s: dict[int, float | None] = field(
        default_factory=lambda: dict(DEFAULT_INTERVALS_S))
    next_due_s: dict[int, float] = field(default_factory=dict)

    def interval_s(self, message_id: int) -> float | None:
        """The current interval, s; None when the message is not streamed."""
        if message_id not in self.intervals_s:
            raise RateError(f"message {message_id} is not one this vehicle streams")
        return self.intervals_s[message_id]

    def set_interval(self, message_id: int, interval_us: float) -> None:
        """SET_MESSAGE_INTERVAL's param2: -1 off, 0 the default, else microseconds."""
        if message_id not in self.intervals_s:
            raise RateError(f"message {message_id} is not one this vehicle streams")
        if interval_us == -1:
            self.intervals_s[message_id] = None
        elif interval_us == 0:
            self.intervals_s[message_id] = DEFAULT_INTERVALS_S[message_id]
        else:
            interval_s = interval_us / 1e6
            if not MIN_INTERVAL_S <= interval_s <= MAX_INTERVAL_S:
                raise RateError(f"interval {interval_us:.0f} us outside "
                                f"[{MIN_INTERVAL_S * 1e6:.0f}, {MAX_INTERVAL_S * 1e6:.0f}] us")
            self.intervals_s[message_id] = interval_s
        self.next_due_s.pop(message_id, None)

    def request_stream(self, stream_id: int, rate_hz: float, start: bool) -> list[int]:
        """REQUEST_DATA_STREAM: a group on (at `rate_hz`, clamped into the bounds) or off; rate
        0 with start also stops it (ArduPilot's reading). Returns the groups changed."""
        if stream_id == STREAM_ALL:
            groups = list(STREAMS)
        elif stream_id in STREAMS:
            groups = [stream_id]
        else:
            raise RateError(f"data stream {stream_id} is not one this vehicle has")
        for group in groups:
            for message_id in STREAMS[group][1]:
                if not start or rate_hz <= 0:
                    self.intervals_s[message_id] = None
                else:
                    self.intervals_s[message_id] = min(max(1.0 / rate_hz, MIN_INTERVAL_S),
                                                       MAX_INTERVAL_S)
                self.next_due_s.pop(message_id, None)
        return groups

    def stream_rate_hz(self, stream_id: int) -> float:
        """The group's rate as an SR0_ parameter shows it (its first message's), Hz; 0 = off."""
        interval = self.intervals_s[STREAMS[stream_id][1][0]]
        return 0.0 if interval is None else round(1.0 / interval, 3)

    def due(self, now_s: float) -> list[int]:
        """The messages due at `now_s`; each one's next deadline moves on its own grid."""
        out = []
        for message_id, interval in self.intervals_s.items():
            if interval is None:
                continue
            deadline = self.next_due_s.get(message_id, 0.0)
            if now_s >= deadline:
                out.append(message_id)
                deadline += interval
                self.next_due_s[message_id] = deadline if deadline > now_s else now_s + interval
        return out
