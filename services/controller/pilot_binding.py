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
  smaller one a replay) and stamps must not go backwards; both may advance only within bounds
  tied to the controller's own arrival clock (`services.common.stream_follow`): a sequence
  number may not jump further than `PILOT_MAX_RATE_HZ` x the arrival time elapsed plus a slack
  (SEQ_JUMP), a stamp may not run ahead of the session's clock offset (STAMP_AHEAD). A command
  beyond them is refused and never becomes the reference, so a forged higher sequence number or
  one command stamped 1e6 s ahead cannot lock the real pilot out: its next command is followed.
- Delayed commands are stale: the pilot's stamps run on its own clock, so the check is relative
  (real time only): arrival minus stamp may exceed the smallest such offset seen in the session
  by at most `max_delay_s`. A command held back by a transport longer than the pilot timeout is
  thus never taken as fresh because it happened to arrive just now.
- RESYNC: the session's commands all broke the bounds for `PILOT_RESYNC_AFTER_S` (never delayed
  ones) and form a consistent run: followed again from there (a pilot clock that really moved,
  or the real pilot left behind by accepted forgeries of an unsigned deployment).
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

from schemas.pilot import PilotCommand
from services.common.stream_follow import Advance, StreamBounds, StreamFollower

PILOT_MAX_RATE_HZ = 1000.0
"""The fastest a pilot publishes: once per poll at its highest poll rate (`--poll-rate` <= 1000)."""
PILOT_RESYNC_AFTER_S = 0.25
"""Half the default pilot timeout: a resync (if one is due) comes before the failsafe."""


class PilotVerdict(enum.StrEnum):
    ACCEPT = "accept"
    TAKEOVER = "takeover"  # accepted, and the binding moved to this session
    NOT_ALLOWED = "not_allowed"  # a source not in the table's allowed sources
    FOREIGN = "foreign"  # another session while bound
    TAKEOVER_REFUSED = "takeover_refused"  # takeover with a stick deflected
    DUPLICATE = "duplicate"  # the same sequence number again
    SEQ_BACKWARDS = "seq_backwards"  # an older sequence number: a replay
    STALE = "stale"  # stamp backwards, or delayed beyond max_delay_s
    SEQ_JUMP = "seq_jump"  # a sequence number further ahead than the elapsed time allows
    STAMP_AHEAD = "stamp_ahead"  # a stamp ahead of the session's clock (e.g. 1e6 s)
    RESYNC = "resync"  # accepted: the session is followed again from this command

    @property
    def accepted(self) -> bool:
        return self in (PilotVerdict.ACCEPT, PilotVerdict.TAKEOVER, PilotVerdict.RESYNC)


_VERDICT = {
    Advance.OK: PilotVerdict.ACCEPT,
    Advance.RESYNC: PilotVerdict.RESYNC,
    Advance.DUPLICATE: PilotVerdict.DUPLICATE,
    Advance.SEQ_BACKWARDS: PilotVerdict.SEQ_BACKWARDS,
    Advance.STAMP_BACKWARDS: PilotVerdict.STALE,
    Advance.DELAYED: PilotVerdict.STALE,
    Advance.SEQ_JUMP: PilotVerdict.SEQ_JUMP,
    Advance.STAMP_AHEAD: PilotVerdict.STAMP_AHEAD,
}


@dataclass(slots=True)
class _SessionState:
    source: str
    session: str
    follower: StreamFollower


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
        self.check_delay = check_delay  # False in lockstep: stamps are sim time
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
            self._current = _SessionState(h.source, h.session, StreamFollower(
                self._bounds(), h.seq, h.stamp_s, arrival_s))
            return verdict
        if c.follower.bounds.max_delay_s != self.max_delay_s:  # the parameter was changed
            c.follower.bounds = self._bounds()
        return _VERDICT[c.follower.check(h.seq, h.stamp_s, arrival_s)]

    def _bounds(self) -> StreamBounds:
        # Accepted stamps may lead the session's first clock offset by a quarter of the delay
        # bound at most, so forgeries within the bounds can never make the real pilot's
        # commands look delayed (DELAYED is the one refusal that never resyncs).
        budget = min(_PILOT_BOUNDS.ahead_budget_s, self.max_delay_s / 4)
        return dataclasses.replace(
            _PILOT_BOUNDS, clock_bounds=self.check_delay, max_delay_s=self.max_delay_s,
            ahead_budget_s=budget, ahead_tolerance_s=min(_PILOT_BOUNDS.ahead_tolerance_s, budget),
            max_stamp_step_s=self.max_delay_s,
            resync_after_s=min(PILOT_RESYNC_AFTER_S, self.max_delay_s / 2))


_PILOT_BOUNDS = StreamBounds(max_rate_hz=PILOT_MAX_RATE_HZ)
