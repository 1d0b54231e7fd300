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
- STALE: the followed session's stamp went backwards (a replay, a late sample) or jumped forward
  by more than `max_jump_s` (a glitch such as one sample stamped 1e6 s): counted, not stepped,
  and the session's clock is not moved by it. So one bad stamp neither freezes the controller
  nor fails it safe; only valid samples count as the IMU being present.
- DISCONTINUITY: such a stamp after the followed session has had no valid sample for
  `silence_s` (its clock really moved; the watchdog has declared the IMU lost meanwhile): a new
  time base starts at this sample. No stamp can freeze the controller on an old clock, and
  none is integrated across.
- STEP: everything else.
"""

from __future__ import annotations

import enum
import math

from schemas.imu import ImuSample

MAX_RATE_RAD_S = 35.0
"""About 2000 deg/s, the largest range of common MEMS gyros (BNO055, LSM6DSL, ICM-42688)."""
MAX_SPECIFIC_FORCE_M_S2 = 16.0 * 9.81
"""16 g, the largest range of the same accelerometers."""
NEW_SESSION_MAX_SEQ = 500
"""A new session is followed only from one of its first samples (5 s at 100 Hz)."""


class ImuVerdict(enum.StrEnum):
    STEP = "step"
    REPEAT = "repeat"
    STALE = "stale"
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


class ImuGuard:
    """The followed IMU session and the continuity of its stamps."""

    def __init__(self, allowed_sources: frozenset[str], silence_s: float,
                 max_jump_s: float) -> None:
        self.allowed_sources = allowed_sources
        self.silence_s = silence_s
        self.max_jump_s = max_jump_s
        self._followed: tuple[str, str] | None = None
        self._last_stamp_s = 0.0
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
        if ident != self._followed:
            if self._followed is not None and (arrival_s - self._last_arrival_s <= self.silence_s
                                               or h.seq > NEW_SESSION_MAX_SEQ):
                return ImuVerdict.FOREIGN
            self._follow(ident, h.stamp_s, arrival_s)
            return ImuVerdict.NEW_SESSION
        last = self._last_stamp_s
        if h.stamp_s == last:
            self._last_arrival_s = arrival_s
            return ImuVerdict.REPEAT
        if h.stamp_s < last or h.stamp_s - last > self.max_jump_s:
            if arrival_s - self._last_arrival_s <= self.silence_s:
                return ImuVerdict.STALE
            self._follow(ident, h.stamp_s, arrival_s)
            return ImuVerdict.DISCONTINUITY
        self._follow(ident, h.stamp_s, arrival_s)
        return ImuVerdict.STEP

    def _follow(self, ident: tuple[str, str], stamp_s: float, arrival_s: float) -> None:
        self._followed = ident
        self._last_stamp_s = stamp_s
        self._last_arrival_s = arrival_s
