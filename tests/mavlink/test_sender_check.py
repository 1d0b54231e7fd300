"""The sender check on real loopback UDP sockets (no Zenoh): `udpout` reads only the ground
station it sends to; `udpin` reads one peer until it falls silent. pymavlink on both ends."""

from __future__ import annotations

import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from services.mavlink.service import guard_udp, open_connection  # noqa: E402
from tests.helpers.procs import free_port  # noqa: E402

pytestmark = [pytest.mark.timeout(30)]


def station(url: str, system_id: int) -> mavutil.mavfile:
    return mavutil.mavlink_connection(url, dialect="ardupilotmega", source_system=system_id,
                                      source_component=190)


def received(conn: mavutil.mavfile, until: int, timeout_s: float = 5.0) -> list[int]:
    """Source systems of the heartbeats read until one from `until` arrives."""
    seen: list[int] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
        if m is not None:
            seen.append(m.get_srcSystem())
            if seen[-1] == until:
                return seen
    raise AssertionError(f"no heartbeat from {until} within {timeout_s} s; got {seen}")


def beat(conn: mavutil.mavfile) -> None:
    conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                            0, 0, 0)


def test_udpout_reads_only_the_station_it_sends_to():
    port = free_port()
    gcs = station(f"udpin:127.0.0.1:{port}", 255)
    bridge = open_connection(f"udpout:127.0.0.1:{port}")
    counters = {"mavlink_other_sender": 0}
    guard_udp(bridge, f"udpout:127.0.0.1:{port}", 3.0, counters, lambda _t: None)
    try:
        bridge.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_AIRSHIP, 3, 0, 0, 0)
        gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=5)  # the station knows us now
        bridge_port = bridge.port.getsockname()[1]
        intruder = station(f"udpout:127.0.0.1:{bridge_port}", 66)
        try:
            for _ in range(5):
                beat(intruder)  # aimed at the bridge's own port
            beat(gcs)  # the station's, sent after the intruder's
            assert received(bridge, until=255) == [255]
        finally:
            intruder.close()
    finally:
        bridge.close()
        gcs.close()


def test_udpin_reads_one_peer_at_a_time():
    port = free_port()
    url = f"udpin:127.0.0.1:{port}"
    bridge = open_connection(url)
    counters = {"mavlink_other_sender": 0}
    announced: list[str] = []
    guard_udp(bridge, url, 0.5, counters, announced.append)
    first, second = station(f"udpout:127.0.0.1:{port}", 201), station(f"udpout:127.0.0.1:{port}",
                                                                      202)
    try:
        beat(first)
        assert received(bridge, until=201) == [201]
        for _ in range(3):
            beat(second)
        beat(first)
        assert received(bridge, until=201) == [201]  # the second's three were dropped
        assert counters["mavlink_other_sender"] == 3
        # the first falls silent for longer than the release time: the second may take over
        deadline = time.monotonic() + 0.6
        while time.monotonic() < deadline:
            bridge.recv_match(blocking=True, timeout=0.05)
        beat(second)
        assert received(bridge, until=202) == [202]
        assert len(announced) == 2 and "was silent" in announced[1]
    finally:
        for c in (first, second, bridge):
            c.close()
