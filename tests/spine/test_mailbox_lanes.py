"""The followed session's own mailbox lane: a flood from any other peer cannot overwrite it, and
memory stays bounded whatever the number of source sessions (no per-session table)."""

from __future__ import annotations

import secrets

from schemas.codec import encode
from schemas.common import Header
from schemas.pilot import PilotCommand
from services.common.bus import _session_lane
from services.common.mailbox import Mailbox

FOLLOWED = "1" * 16


def command(session: str, seq: int) -> bytes:
    return encode(PilotCommand(header=Header(source="pilot", session=session, seq=seq,
                                             stamp_s=0.01 * seq)))


def test_a_flood_in_the_other_lane_never_overwrites_the_followed_one():
    box = Mailbox(8)
    lane = _session_lane(lambda: FOLLOWED)
    for i in range(5):
        data = command(FOLLOWED, i)
        assert box.offer(data, lane(data))
        for _ in range(10_000):  # junk, and fresh random sessions, between each real command
            box.offer(b"{}", lane(b"{}"))
            junk = command(secrets.token_hex(8), i)
            box.offer(junk, lane(junk))
    items = box.take_all()
    assert items is not None and len(items) == 5 + 8, "bounded: two lanes of 8 at most"
    assert items[:5] == [command(FOLLOWED, i) for i in range(5)], "all real ones, first"
    assert box.followed_overwritten == 0 and box.overwritten == 5 * 20_000 - 8


def test_the_followed_lane_keeps_its_own_newest_when_it_overflows():
    dropped: list[bool] = []
    box = Mailbox(2, on_overwrite=lambda: dropped.append(False),
                  on_followed_overwrite=lambda: dropped.append(True))
    for i in range(3):
        box.offer(i, followed=True)
    box.offer("junk")
    assert box.take_all() == [1, 2, "junk"] and dropped == [True]


def test_what_goes_to_the_followed_lane():
    lane = _session_lane(lambda: FOLLOWED)
    assert lane(command(FOLLOWED, 1))
    assert not lane(command("2" * 16, 1)) and not lane(b"{}") and not lane(b"\x00" * 100)
    assert not _session_lane(lambda: None)(command(FOLLOWED, 1)), "nothing followed yet"
    assert not _session_lane(None)(command(FOLLOWED, 1))
