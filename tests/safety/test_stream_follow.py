"""The stream bounds (`services.common.stream_follow`) with explicit arrival times: what is refused,
that nothing refused becomes the reference, and when a stream is followed again."""

from __future__ import annotations

from services.common.stream_follow import Advance, StreamBounds, StreamFollower

BOUNDS = StreamBounds(max_rate_hz=200.0, max_delay_s=0.5)
OFFSET = 900.0  # arrival minus stamp of the real publisher (its clock is its own)


class Stream:
    """A real publisher at 50 Hz: seq + 1 and stamp + 20 ms per message, arriving on time."""

    def __init__(self, bounds: StreamBounds = BOUNDS) -> None:
        self.seq, self.t = 0, 1000.0
        self.follower = StreamFollower(bounds, self.seq, self.t - OFFSET, self.t)

    def next(self, dt: float = 0.02) -> Advance:
        self.seq += 1
        self.t += dt
        return self.follower.check(self.seq, self.t - OFFSET, self.t)

    def forge(self, seq: int, stamp: float, **kw: float) -> Advance:
        return self.follower.check(seq, stamp, self.t, **kw)


def test_a_forged_higher_sequence_number_is_refused_and_the_real_stream_goes_on():
    s = Stream()
    for _ in range(10):
        assert s.next() is Advance.OK
    assert s.forge(s.seq + 1000, s.t - OFFSET) is Advance.SEQ_JUMP
    assert s.forge(s.seq + 10**9, s.t - OFFSET + 0.001) is Advance.SEQ_JUMP
    assert s.next() is Advance.OK, "followed again at its next message"
    assert s.follower.last_seq == s.seq


def test_a_stamp_1e6_s_ahead_or_0_29_s_ahead_is_refused_and_never_the_reference():
    s = Stream()
    s.next()
    assert s.forge(s.seq + 1, 1e6) is Advance.STAMP_AHEAD
    assert s.forge(s.seq + 1, s.t - OFFSET + 0.29) is Advance.STAMP_AHEAD
    for _ in range(5):
        assert s.next() is Advance.OK


def test_a_real_gap_is_within_the_bounds():
    s = Stream()
    s.next()
    s.seq += 75  # 1.5 s of messages lost (a router restart), the clocks ran on
    assert s.next(dt=1.5) is Advance.OK


def test_a_delayed_burst_is_within_the_bounds_and_a_held_back_message_is_delayed():
    s = Stream()
    s.next()
    t0 = s.t
    s.t += 0.3  # 15 messages held back 0.3 s, then delivered together
    for k in range(1, 16):
        s.seq += 1
        assert s.follower.check(s.seq, t0 + 0.02 * k - OFFSET, s.t) is Advance.OK
    s.seq += 1  # the next one, held back 0.6 s
    late = s.follower.last_stamp_s + 0.02
    assert s.follower.check(s.seq, late, late + OFFSET + 0.6) is Advance.DELAYED


def test_forgeries_within_the_bounds_cannot_ratchet_the_stamps_ahead():
    s = Stream()
    s.next()
    lead = 0.0
    for i in range(1000):  # each 40 ms ahead of the last accepted one, all at once
        stamp = s.follower.last_stamp_s + 0.04
        if s.forge(s.seq + 1 + i, stamp).accepted:
            lead = stamp - (s.t - OFFSET)
    assert 0 < lead <= BOUNDS.ahead_budget_s + 1e-9


def test_the_real_stream_is_followed_again_once_accepted_forgeries_stop():
    s = Stream()
    s.next()
    # An unsigned forger within the bounds: accepted, its sequence numbers 16 ahead each time.
    for _ in range(20):
        s.t += 0.02
        s.forge(s.follower.last_seq + 16, s.t - OFFSET)
    forged_seq = s.follower.last_seq
    seen = []
    for _ in range(30):  # the real publisher, far behind in sequence numbers
        seen.append(s.next())
    assert Advance.RESYNC in seen and s.follower.last_seq < forged_seq
    resync_at = seen.index(Advance.RESYNC)
    assert resync_at * 0.02 <= BOUNDS.resync_after_s + 0.02
    assert all(v is Advance.OK for v in seen[resync_at + 1:])


def test_no_resync_while_the_real_stream_is_accepted():
    s = Stream()
    for i in range(100):  # a consistent forged stream 100 s ahead, beside the real one
        assert s.next() is Advance.OK
        assert s.forge(10_000 + i, s.t - OFFSET + 100.0) in (Advance.STAMP_AHEAD,
                                                              Advance.SEQ_JUMP)


def test_a_replayed_run_is_never_resynced_to():
    s = Stream()
    recorded = []
    for _ in range(50):
        s.next()
        recorded.append((s.seq, s.t - OFFSET))
    # The real publisher stops; its recording is replayed at its own pace a second later.
    s.t += 1.0
    for seq, stamp in recorded:
        s.t += 0.02
        assert not s.follower.check(seq, stamp, s.t).accepted


def test_a_clock_that_really_moved_is_followed_again_after_the_resync_time():
    s = Stream()
    s.next()
    verdicts = []
    for _ in range(30):
        s.seq += 1
        s.t += 0.02
        verdicts.append(s.follower.check(s.seq, s.t - OFFSET + 100.0, s.t))
    assert verdicts[0] is Advance.STAMP_AHEAD and Advance.RESYNC in verdicts
    assert verdicts[-1] is Advance.OK


def test_the_own_clock_bound_refuses_an_answer_to_a_sample_not_yet_sent():
    b = StreamBounds(max_rate_hz=2100.0, clock_bounds=False, own_clock_tolerance_s=0.25)
    f = StreamFollower(b, 0, 1.0, 50.0)
    assert f.check(1, 1.01, 50.01, max_stamp_s=1.01) is Advance.OK
    assert f.check(2, 1.5, 50.02, max_stamp_s=1.02) is Advance.STAMP_AHEAD
    for k in range(40):  # a forged stream ahead of the driver's clock never resyncs
        assert f.check(3 + k, 1e6 + k, 50.03 + 0.01 * k, max_stamp_s=1.02) \
            is Advance.STAMP_AHEAD
    assert f.check(3, 1.03, 51.0, max_stamp_s=1.03) is Advance.OK


def test_without_clock_bounds_a_stamp_advances_at_most_one_step_bound():
    b = StreamBounds(max_rate_hz=1000.0, clock_bounds=False, max_stamp_step_s=0.3)
    f = StreamFollower(b, 0, 0.0, 0.0)
    assert f.check(1, 5.0, 0.0001) is Advance.STAMP_AHEAD  # lockstep may run fast, not 5 s
    assert f.check(1, 0.01, 0.0002) is Advance.OK


def test_a_late_burst_thinned_by_the_ingress_limit_is_within_the_bounds():
    s = Stream(StreamBounds(max_rate_hz=100.0, max_delay_s=0.5))
    s.next()
    # 20 messages sent over 0.4 s arrive together; the link keeps the first only, and the next
    # one comes 20 ms later: 21 sequence numbers in 20 ms of arrival, 0.4 s of stamps.
    sent_at = s.t
    s.t += 0.4
    assert s.follower.check(s.seq + 1, sent_at + 0.02 - OFFSET, s.t) is Advance.OK
    s.seq += 22
    s.t += 0.02
    assert s.follower.check(s.seq, sent_at + 0.42 - OFFSET, s.t) is Advance.OK
    # but a forged jump cannot borrow time from a stamp beyond the bounds
    assert s.forge(s.seq + 1000, s.t - OFFSET + 30.0) is Advance.SEQ_JUMP
