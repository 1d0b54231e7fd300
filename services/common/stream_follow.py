"""How far a followed stream's sequence numbers and stamps may advance, judged on the receiver's
own arrival clock, so that no single message, forged or glitched, becomes the new reference.

Pure: no transport, no clock; arrival times are passed in (host monotonic seconds).

One `StreamFollower` follows one (source, session) for one receiver: the pilot's commands in the
controller, the controller's motor commands in the driver, the driver's IMU samples in the
controller. A message is judged against the last one accepted:

- DUPLICATE / SEQ_BACKWARDS: its sequence number is the last one again, or older (a replay).
- STAMP_BACKWARDS: its stamp is older than the last accepted one.
- DELAYED: (when `max_delay_s` is set) arrival minus stamp exceeds the smallest such offset seen
  by more than `max_delay_s`: the transport held it back.
- SEQ_JUMP: the sequence number advanced by more than the time elapsed since the last accepted
  message allows at `max_rate_hz`, plus `seq_slack`: the arrival time elapsed, or the stamps'
  progress when the stamp is within its bounds (a late burst was sent over that time). A real
  publisher cannot have sent more messages than that meanwhile; a forged "higher sequence
  number" can.
- STAMP_AHEAD: the stamp runs ahead of the receiver's own clock. With `clock_bounds`, the
  session's clock offset (arrival minus stamp) may fall below the smallest seen by at most
  `ahead_tolerance_s` per message and by at most `ahead_budget_s` in all below the session's
  first offset, so accepted messages cannot ratchet the reference forward one tolerance at a
  time. With `max_stamp_s` given (the driver knows the newest stamp it published itself), the
  stamp may not exceed it by more than `own_clock_tolerance_s`. Without `clock_bounds`
  (lockstep: stamps are sim time, which may run faster than the host's), a stamp may advance by
  at most `max_stamp_step_s` from one message to the next.

A refused message is never adopted: the legitimate stream's next message is judged against the
last accepted one, as if the forgery had not been sent.

RESYNC is the one way a stream that breaks the bounds for good is followed again (a publisher's
clock that really moved, or a legitimate stream left behind by accepted forgeries): nothing of the
session accepted for `resync_after_s` while its refused messages form a consistent run of at
least `resync_run` (sequence and stamp increasing within the bounds above, message to message).
Delayed messages and messages ahead of the receiver's own clock never make such a run. While the
legitimate stream is accepted, no resync happens, so a forged stream running beside it is never
adopted.

Without message signatures this is what the bounds can and cannot do: a process that copies the
session id and sends values within the bounds is accepted like the real publisher (that is what
signing fixes); what the bounds guarantee is that no message beyond them is adopted, that the
reference cannot be pushed more than `ahead_budget_s` ahead in stamps, and that the legitimate
stream is followed again at its next message after a refused one, or after `resync_after_s` once
accepted forgeries stop.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Advance(enum.StrEnum):
    OK = "ok"
    RESYNC = "resync"  # accepted: the reference starts again at this message
    DUPLICATE = "duplicate"
    SEQ_BACKWARDS = "seq_backwards"
    STAMP_BACKWARDS = "stamp_backwards"
    DELAYED = "delayed"
    SEQ_JUMP = "seq_jump"
    STAMP_AHEAD = "stamp_ahead"

    @property
    def accepted(self) -> bool:
        return self in (Advance.OK, Advance.RESYNC)


_NEVER_RESYNC = frozenset({Advance.DELAYED, Advance.DUPLICATE})


@dataclass(frozen=True, slots=True)
class StreamBounds:
    """The bounds of one followed stream (see the module docstring)."""

    max_rate_hz: float
    """The fastest a real publisher of the topic sends, per second of arrival time."""
    seq_slack: int = 16
    """Sequence numbers a burst may advance beyond `max_rate_hz` x elapsed arrival time."""
    clock_bounds: bool = True
    """Stamps are on a clock that runs with the receiver's (False: lockstep sim time)."""
    ahead_tolerance_s: float = 0.05
    ahead_budget_s: float = 0.2
    max_delay_s: float | None = None
    own_clock_tolerance_s: float = 0.25
    max_stamp_step_s: float | None = None
    resync_after_s: float = 0.25
    resync_run: int = 3


@dataclass(slots=True)
class _Point:
    seq: int
    stamp_s: float
    arrival_s: float


class StreamFollower:
    """The reference of one followed session; `check` judges and (if accepted) adopts."""

    def __init__(self, bounds: StreamBounds, seq: int, stamp_s: float, arrival_s: float) -> None:
        self.bounds = bounds
        self._start(seq, stamp_s, arrival_s)

    def _start(self, seq: int, stamp_s: float, arrival_s: float) -> None:
        self._last = _Point(seq, stamp_s, arrival_s)
        self._first_offset_s = arrival_s - stamp_s
        self._min_offset_s = self._first_offset_s
        self._run: _Point | None = None
        self._run_length = 0

    @property
    def last_seq(self) -> int:
        return self._last.seq

    @property
    def last_stamp_s(self) -> float:
        return self._last.stamp_s

    @property
    def last_arrival_s(self) -> float:
        """Arrival of the last accepted message."""
        return self._last.arrival_s

    def check(self, seq: int, stamp_s: float, arrival_s: float,
              max_stamp_s: float | None = None) -> Advance:
        verdict = self._judge(self._last, seq, stamp_s, arrival_s, max_stamp_s, reference=True)
        if verdict.accepted:
            self._adopt(seq, stamp_s, arrival_s)
            return verdict
        if self._extends_run(seq, stamp_s, arrival_s, max_stamp_s, verdict) and (
                self._run_length >= self.bounds.resync_run
                and arrival_s - self._last.arrival_s >= self.bounds.resync_after_s):
            self._start(seq, stamp_s, arrival_s)
            return Advance.RESYNC
        return verdict

    def _judge(self, last: _Point, seq: int, stamp_s: float, arrival_s: float,
               max_stamp_s: float | None, *, reference: bool) -> Advance:
        b = self.bounds
        if seq == last.seq:
            return Advance.DUPLICATE
        if seq < last.seq:
            return Advance.SEQ_BACKWARDS
        if stamp_s < last.stamp_s:
            return Advance.STAMP_BACKWARDS
        offset = arrival_s - stamp_s
        if reference and b.clock_bounds and b.max_delay_s is not None \
                and offset - self._min_offset_s > b.max_delay_s:
            return Advance.DELAYED
        elapsed = max(arrival_s - last.arrival_s, 0.0)
        stamp_ahead = self._stamp_ahead(last, stamp_s, offset, elapsed, max_stamp_s, reference)
        if not stamp_ahead:
            # The stamp is within the bounds, so its progress is the publisher's own elapsed
            # time: a burst that arrived late (its first message was the last one accepted, the
            # rest thinned by the ingress limit) was sent over that much time, not over the few
            # milliseconds of arrival since. It can add at most the stamp tolerance.
            elapsed = max(elapsed, stamp_s - last.stamp_s)
        if seq - last.seq > b.seq_slack + b.max_rate_hz * elapsed:
            return Advance.SEQ_JUMP
        if stamp_ahead:
            return Advance.STAMP_AHEAD
        return Advance.OK

    def _stamp_ahead(self, last: _Point, stamp_s: float, offset: float, elapsed: float,
                     max_stamp_s: float | None, reference: bool) -> bool:
        b = self.bounds
        if max_stamp_s is not None and stamp_s > max_stamp_s + b.own_clock_tolerance_s:
            return True
        if not b.clock_bounds:
            return b.max_stamp_step_s is not None and stamp_s - last.stamp_s > b.max_stamp_step_s
        if reference:
            floor = max(self._min_offset_s - b.ahead_tolerance_s,
                        self._first_offset_s - b.ahead_budget_s)
            return offset < floor
        return stamp_s - last.stamp_s > elapsed + b.ahead_tolerance_s

    def _adopt(self, seq: int, stamp_s: float, arrival_s: float) -> None:
        self._last = _Point(seq, stamp_s, arrival_s)
        self._min_offset_s = min(self._min_offset_s, arrival_s - stamp_s)
        self._run, self._run_length = None, 0

    def _extends_run(self, seq: int, stamp_s: float, arrival_s: float,
                     max_stamp_s: float | None, verdict: Advance) -> bool:
        """Count this refused message into the run of mutually consistent refused ones."""
        b = self.bounds
        own_ahead = max_stamp_s is not None and stamp_s > max_stamp_s + b.own_clock_tolerance_s
        # A replay is refused as going backwards before its delay is looked at: judge the delay
        # here too, so no replayed run (stamps of the past) is ever resynced to.
        delayed = (b.clock_bounds and b.max_delay_s is not None
                   and (arrival_s - stamp_s) - self._min_offset_s > b.max_delay_s)
        if verdict in _NEVER_RESYNC or own_ahead or delayed:
            self._run, self._run_length = None, 0
            return False
        run = self._run
        if run is not None and self._judge(run, seq, stamp_s, arrival_s, None,
                                           reference=False) is Advance.OK:
            self._run_length += 1
        else:
            self._run_length = 1
        self._run = _Point(seq, stamp_s, arrival_s)
        return True
