"""Which pilot the controller follows, and which of its commands are fresh enough to act on.

Pure: no transport, no clock; arrival times are passed in (host monotonic seconds).

Rules:
- Only sources named in the topic table (`PILOT_COMMAND.allowed_sources`) are heard at all.
- One pilot at a time: while the vehicle is armed (or in FAILSAFE) the controller is bound to
  the (source, session) whose command armed it. Commands of any other session are counted and
  ignored, so a second pilot program, a replay from another run, or a restarted pilot cannot
  fly the vehicle. Disarming releases the binding; the next arming chooses again.
- Taking over is explicit: a command with `takeover` set, from an allowed source, with the
  sticks centred, rebinds to its session (the service logs it). With a stick deflected it is
  refused, so a takeover never lurches the vehicle.
- Within the followed session, sequence numbers must increase (an equal one is a duplicate, a
  smaller one a replay) and stamps must not go backwards.
- Delayed commands are stale: the pilot's stamps run on its own clock, so the check is relative
  (real time only): arrival minus stamp may exceed the smallest such offset seen in the session
  by at most `max_delay_s`. A command held back by a transport longer than the pilot timeout is
  thus never taken as fresh because it happened to arrive just now.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from schemas.pilot import PilotCommand


class PilotVerdict(enum.StrEnum):
    ACCEPT = "accept"
    TAKEOVER = "takeover"  # accepted, and the binding moved to this session
    NOT_ALLOWED = "not_allowed"  # a source not in the table's allowed sources
    FOREIGN = "foreign"  # another session while bound
    TAKEOVER_REFUSED = "takeover_refused"  # takeover with a stick deflected
    DUPLICATE = "duplicate"  # the same sequence number again
    SEQ_BACKWARDS = "seq_backwards"  # an older sequence number: a replay
    STALE = "stale"  # stamp backwards, or delayed beyond max_delay_s

    @property
    def accepted(self) -> bool:
        return self in (PilotVerdict.ACCEPT, PilotVerdict.TAKEOVER)


@dataclass(slots=True)
class _SessionState:
    source: str
    session: str
    last_seq: int
    last_stamp_s: float
    min_offset_s: float


def _centred(cmd: PilotCommand, tolerance_norm: float) -> bool:
    return all(
        abs(v) <= tolerance_norm
        for v in (cmd.surge_norm, cmd.sway_norm, cmd.heave_norm, cmd.yaw_norm)
    )


class PilotBinding:
    """The followed pilot session and its freshness checks."""

    def __init__(self, allowed_sources: frozenset[str], max_delay_s: float,
                 check_delay: bool = True) -> None:
        self.allowed_sources = allowed_sources
        self.max_delay_s = max_delay_s
        self.check_delay = check_delay
        self._current: _SessionState | None = None
        self._bound = False

    @property
    def bound(self) -> bool:
        return self._bound

    @property
    def followed(self) -> tuple[str, str] | None:
        """(source, session) of the session being followed, if any."""
        c = self._current
        return None if c is None else (c.source, c.session)

    def bind(self) -> None:
        """The vehicle armed on the followed session's command: follow only it from now on."""
        if self._current is not None:
            self._bound = True

    def release(self) -> None:
        """The vehicle disarmed: the next arming may come from any allowed pilot."""
        self._bound = False

    def check(self, cmd: PilotCommand, arrival_s: float,
              neutral_tolerance_norm: float) -> PilotVerdict:
        h = cmd.header
        if h.source not in self.allowed_sources:
            return PilotVerdict.NOT_ALLOWED
        offset = arrival_s - h.stamp_s
        c = self._current
        if c is None or (c.source, c.session) != (h.source, h.session):
            if self._bound and c is not None:
                if not cmd.takeover:
                    return PilotVerdict.FOREIGN
                if not _centred(cmd, neutral_tolerance_norm):
                    return PilotVerdict.TAKEOVER_REFUSED
                verdict = PilotVerdict.TAKEOVER
            else:
                verdict = PilotVerdict.ACCEPT  # unbound: follow the newest allowed session
            self._current = _SessionState(h.source, h.session, h.seq, h.stamp_s, offset)
            return verdict
        if h.seq == c.last_seq:
            return PilotVerdict.DUPLICATE
        if h.seq < c.last_seq:
            return PilotVerdict.SEQ_BACKWARDS
        if h.stamp_s < c.last_stamp_s:
            return PilotVerdict.STALE
        if self.check_delay and offset - c.min_offset_s > self.max_delay_s:
            return PilotVerdict.STALE
        c.last_seq, c.last_stamp_s = h.seq, h.stamp_s
        c.min_offset_s = min(c.min_offset_s, offset)
        return PilotVerdict.ACCEPT
