"""The Bus protocol, one suite run on both implementations: the in-memory bus and real Zenoh.

The Zenoh case opens two sessions in this process over an explicit loopback endpoint (multicast
off); cross-process behaviour is tested in tests/spine/test_bus.py and tests/safety.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pytest

from schemas.common import Header
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from schemas.topics import HEARTBEAT, IMU, PILOT_COMMAND, PRESENCE
from services.common.bus import Bus, ZenohBus
from services.common.mailbox import Mailbox
from services.common.memory_bus import MemoryBus
from services.common.zenoh_config import ZenohSettings, build_config
from tests.helpers.procs import free_port


def wait_until(predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


@contextmanager
def zenoh_pair(vid_a: str, vid_b: str) -> Iterator[tuple[Bus, Bus]]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with ZenohBus(build_config(ZenohSettings(listen=(endpoint,))), vid_a) as a, \
            ZenohBus(build_config(ZenohSettings(connect=(endpoint,))), vid_b) as b:
        time.sleep(0.5)  # the link and the declarations propagate
        yield a, b


@contextmanager
def memory_pair(vid_a: str, vid_b: str) -> Iterator[tuple[Bus, Bus]]:
    hub: dict = {}
    with MemoryBus(vid_a, hub) as a, MemoryBus(vid_b, hub) as b:
        yield a, b


@pytest.fixture(params=["memory", "zenoh"])
def pair(request):
    factory = memory_pair if request.param == "memory" else zenoh_pair
    if request.param == "zenoh":
        request.applymarker(pytest.mark.zenoh)
    return factory


def imu(seq: int) -> ImuSample:
    return ImuSample(header=Header(source="driver", seq=seq, stamp_s=seq * 0.01),
                     gyro_rad_s=(0.0, 0.0, 0.0), accel_m_s2=(0.0, 0.0, -9.81))


@pytest.mark.timeout(30)
def test_publish_subscribe_in_order_with_rejects_counted_by_kind(pair):
    with pair("v1", "v1") as (rx, tx):
        got: list[int] = []
        rx.subscribe(IMU, lambda m, _k: got.append(m.header.seq))
        time.sleep(0.2 if isinstance(rx, ZenohBus) else 0)
        pub = tx.publisher(IMU)
        pub.put(imu(0))
        tx.put_raw(IMU.key("v1"), b"not json")
        tx.put_raw(IMU.key("v1"), b'{"header": {}, "header": {}}')
        tx.put_raw(IMU.key("v1"), b" " * (IMU.max_payload_bytes + 1))
        tx.put_raw("blimp/*/imu", b"{}")  # a wildcard put reaches every vehicle's subscriber
        pub.put(imu(1))
        assert wait_until(lambda: len(got) == 2 and rx.stats.topics["imu"].rejected == 4)
        counters = rx.stats.topics["imu"]
        assert got == [0, 1]
        assert dict(counters.rejected_by_kind) == {
            "malformed": 1, "duplicate_key": 1, "oversized": 1, "key": 1}
        assert rx.stats.as_counters()["imu.rejected.key"] == 1


@pytest.mark.timeout(30)
def test_other_vehicles_are_isolated_and_wildcard_subscriptions_see_only_real_ids(pair):
    with pair("v1", "v2") as (rx, tx):
        mine: list[str] = []
        every: list[str] = []
        rx.subscribe(PILOT_COMMAND, lambda _m, k: mine.append(k))
        rx.subscribe(HEARTBEAT, lambda _m, k: every.append(k), vehicle_id="*")
        time.sleep(0.2 if isinstance(rx, ZenohBus) else 0)
        tx.publisher(PILOT_COMMAND).put(PilotCommand(header=Header(source="pilot", seq=0,
                                                                   stamp_s=0)))
        beat = Heartbeat(header=Header(source="pilot", seq=0, stamp_s=0), service="pilot",
                         state=ServiceState.RUNNING, uptime_s=0)
        tx.publisher(HEARTBEAT, service="pilot").put(beat)
        tx.put_raw("blimp/*/health/pilot", beat.model_dump_json().encode())
        assert wait_until(lambda: every and rx.stats.topics["heartbeat"].rejected == 1)
        assert every == ["blimp/v2/health/pilot"] and mine == []


@pytest.mark.timeout(30)
def test_queryable_answers_and_refuses_oversized_requests(pair):
    with pair("v1", "v1") as (server, client):
        seen: list[bytes | None] = []

        def handler(payload: bytes | None) -> bytes:
            seen.append(payload)
            return b'{"ok": true}'

        server.declare_queryable("blimp/v1/controller/params", handler, max_payload_bytes=64)
        time.sleep(0.3 if isinstance(server, ZenohBus) else 0)
        assert client.query("blimp/v1/controller/params", b'{"op": "get"}') == [b'{"ok": true}']
        [refused] = client.query("blimp/v1/controller/params", b"x" * 65)
        assert b'"ok": false' in refused and seen == [b'{"op": "get"}']
        assert client.query("blimp/v2/controller/params", b"{}", timeout_s=0.5) == []


@pytest.mark.timeout(30)
def test_liveliness_tokens_appear_and_go_with_their_session(pair):
    with pair("v1", "v1") as (watcher, peer):
        events: list[tuple[str, bool]] = []
        lock = threading.Lock()

        def on_token(key: str, alive: bool) -> None:
            with lock:
                events.append((key, alive))

        key = PRESENCE.key("v1", service="driver")
        watcher.subscribe_liveliness(PRESENCE.wildcard("v1"), on_token)
        time.sleep(0.2 if isinstance(watcher, ZenohBus) else 0)
        peer.declare_token(key)
        assert wait_until(lambda: (key, True) in events)
        peer.close()
        assert wait_until(lambda: (key, False) in events)


@pytest.mark.timeout(30)
def test_a_failing_callback_is_counted_every_time_and_logged_once_per_burst(pair, caplog):
    with pair("v1", "v1") as (rx, tx):
        rx.subscribe(IMU, lambda _m, _k: 1 / 0)
        time.sleep(0.2 if isinstance(rx, ZenohBus) else 0)
        pub = tx.publisher(IMU)
        with caplog.at_level(logging.ERROR, logger="bus"):
            for seq in range(5):
                pub.put(imu(seq))
            assert wait_until(lambda: rx.stats.callback_errors == 5)
        reports = [r for r in caplog.records if "callback for imu failed" in r.getMessage()]
        assert len(reports) == 1 and reports[0].exc_info is not None


def test_mailbox_keeps_the_newest_and_counts_what_it_dropped():
    dropped: list[int] = []
    box = Mailbox(3, on_overwrite=lambda: dropped.append(1))
    for i in range(10):
        assert box.offer(i)
    assert box.take_all() == [7, 8, 9]
    assert box.overwritten == 7 and len(dropped) == 7 and box.offered == 10


def test_mailbox_wakes_its_consumer_and_close_unblocks_it():
    box = Mailbox(4)
    got: list[list[int] | None] = []
    consumer = threading.Thread(target=lambda: [got.append(box.take_all()) for _ in range(2)])
    consumer.start()
    box.offer(1)
    assert wait_until(lambda: got == [[1]], 5.0)
    box.close()
    consumer.join(5.0)
    assert not consumer.is_alive() and got == [[1], None]
    assert not box.offer(2)
