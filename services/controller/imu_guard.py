"""Which IMU samples the controller may step on, and when its time base must start again.

Pure: no transport, no clock; arrival times are passed in (host monotonic seconds).

The IMU stamp is the vehicle clock: it times every window and integrator, so a sample that
breaks it must not be stepped as if nothing happened. Verdicts:
- FOREIGN: a source not in `IMU.allowed_sources`, or another session while the followed one is
  alive (its last sample is younger than `silence_s`). A spoofing process on the bus cannot
  displace a live driver.
- IMPLAUSIBLE: rates or specific force beyond any real sensor's range (the schema already refused
  NaN and infinity): counted, never stepped.
- REPEAT: the followed session's last stamp again (a lockstep re-send): answered, not stepped.
- NEW_SESSION: another session after the followed one fell silent (a driver restart), or the
  very first sample. Recognised at its first sample: its stamps start a new time base. A
  session that joins late in its own life (sequence number beyond `NEW_SESSION_MAX_SEQ`, i.e. it
  has been publishing for a while elsewhere) is FOREIGN: a restarted driver starts from 0, and
  only its first few samples may be lost while links come up. This stops a process that waited
  for a stall of the real driver; it is no proof (the router's access control is).
- STALE: the followed session's stamp (or sequence number) went backwards: a replay, a late
  sample. Counted, not stepped, and the session's clock is not moved by it.
- STAMP_AHEAD / SEQ_JUMP: the stamp runs ahead of the session's clock as the controller's own
  arrival clock measures it (beyond a 50 ms tolerance: one sample stamped 1e6 s, or 0.29 s, is
  refused), or the sequence number jumped further than the elapsed arrival time allows
  (`services.common.stream_follow`). Counted, not stepped, never the new reference: the real
  driver's next sample is stepped as if the forgery had not been sent. In lockstep (sim time, no
  relation to the host clock) a stamp may advance by at most `max_jump_s` per sample instead.
  So one bad stamp neither freezes the controller nor fails it safe; only valid samples count
  as the IMU being present, and only steps taken on them reset the watchdog.
- DISCONTINUITY: the time base starts again at this sample: either the stamp advanced by more
  than `max_jump_s` in step with the arrival clock (samples were lost: the watchdog has declared
  the IMU lost meanwhile, and nothing is integrated across the gap), or the followed session's
  samples all broke the bounds for `silence_s` and form a consistent run (its clock really
  moved). No stamp can freeze the controller on an old clock.
- STEP: everything else.
"""

from __future__ import annotations

import enum
import math

from schemas.imu import ImuSample
from services.common.stream_follow import Advance, StreamBounds, StreamFollower

MAX_RATE_RAD_S = 35.0
"""About 2000 deg/s, the largest range of common MEMS gyros (BNO055, LSM6DSL, ICM-42688)."""
MAX_SPECIFIC_FORCE_M_S2 = 16.0 * 9.81
"""16 g, the largest range of the same accelerometers."""
NEW_SESSION_MAX_SEQ = 500
"""A new session is followed only from one of its first samples (5 s at 100 Hz)."""
IMU_MAX_RATE_HZ = 1000.0
"""The driver's highest IMU rate (`--imu-rate` <= 1000)."""


class ImuVerdict(enum.StrEnum):
    STEP = "step"
    REPEAT = "repeat"
    STALE = "stale"
    STAMP_AHEAD = "stamp_ahead"
    SEQ_JUMP = "seq_jump"
    NEW_SESSION = "new_session"
    DISCONTINUITY = "discontinuity"
    FOREIGN = "foreign"
    IMPLAUSIBLE = "implausible"

    @property
    def steps(self) -> bool:
        return self in (ImuVerdict.STEP, ImuVerdict.NEW_SESSION, ImuVerdict.DISCONTINUITY)


def plausible(sample: ImuSample) -> bool:
    if any(abs(w) > MAX_RATE_RAD_S for w in sample.gyro_rad_s):
        return False
    return math.sqrt(sum(a * a for a in sample.accel_m_s2)) <= MAX_SPECIFIC_FORCE_M_S2


_VERDICT = {
    Advance.DUPLICATE: ImuVerdict.STALE,
    Advance.SEQ_BACKWARDS: ImuVerdict.STALE,
    Advance.STAMP_BACKWARDS: ImuVerdict.STALE,
    Advance.DELAYED: ImuVerdict.STALE,
    Advance.SEQ_JUMP: ImuVerdict.SEQ_JUMP,
    Advance.STAMP_AHEAD: ImuVerdict.STAMP_AHEAD,
    Advance.RESYNC: ImuVerdict.DISCONTINUITY,
}


class ImuGuard:
    """The followed IMU session and the continuity of its stamps."""

    def __init__(self, allowed_sources: frozenset[str], silence_s: float,
                 max_jump_s: float, clock_bounds: bool = True) -> None:
        self.allowed_sources = allowed_sources
        self.silence_s = silence_s
        self.max_jump_s = max_jump_s
        self._bounds = StreamBounds(max_rate_hz=IMU_MAX_RATE_HZ, clock_bounds=clock_bounds,
                                    max_stamp_step_s=max_jump_s, resync_after_s=silence_s)
        self._follower: StreamFollower | None = None
        self._followed: tuple[str, str] | None = None
        self._last_arrival_s = -math.inf

    @property
    def followed(self) -> tuple[str, str] | None:
        return self._followed

    @property
    def last_arrival_s(self) -> float:
        """Arrival of the followed session's last valid (stepped or repeated) sample."""
        return self._last_arrival_s

    def check(self, sample: ImuSample, arrival_s: float) -> ImuVerdict:
        h = sample.header
        if h.source not in self.allowed_sources:
            return ImuVerdict.FOREIGN
        if not plausible(sample):
            return ImuVerdict.IMPLAUSIBLE
        ident = (h.source, h.session)
        follower = self._follower
        if ident != self._followed or follower is None:
            if self._followed is not None and (arrival_s - self._last_arrival_s <= self.silence_s
                                               or h.seq > NEW_SESSION_MAX_SEQ):
                return ImuVerdict.FOREIGN
            self._followed = ident
            self._follower = StreamFollower(self._bounds, h.seq, h.stamp_s, arrival_s)
            self._last_arrival_s = arrival_s
            return ImuVerdict.NEW_SESSION
        last_stamp = follower.last_stamp_s
        if h.stamp_s == last_stamp:
            self._last_arrival_s = arrival_s
            return ImuVerdict.REPEAT
        advance = follower.check(h.seq, h.stamp_s, arrival_s)
        if not advance.accepted:
            return _VERDICT[advance]
        self._last_arrival_s = arrival_s
        if advance is Advance.RESYNC or h.stamp_s - last_stamp > self.max_jump_s:
            return ImuVerdict.DISCONTINUITY
        return ImuVerdict.STEP
