"""Telemetry's health table of one vehicle: a service that stopped says how it ran, one silent
for longer than `stale_after_s` is marked STALE, and every topic seen has its rate and counts."""

from __future__ import annotations

from dashboards.health import health_summary
from schemas.common import Header
from schemas.health import Heartbeat, ServiceState


def beat(service: str, state: ServiceState, uptime_s: float) -> Heartbeat:
    return Heartbeat(header=Header(source=service, seq=0, stamp_s=0.0), service=service,
                     state=state, uptime_s=uptime_s)


def test_stopped_and_stale_services_and_topic_counts():
    table = health_summary(
        last_heartbeat={"driver": beat("driver", ServiceState.STOPPING, 30.0),
                        "pilot": beat("pilot", ServiceState.RUNNING, 12.0)},
        last_arrival_s={"driver": 99.0, "pilot": 90.0},
        last_live_state={"driver": "degraded", "pilot": "running"},
        rates_hz={"imu": 99.5}, counts={"imu": {"received": 10, "dropped": 1, "rejected": 2},
                                         "heartbeat": {"received": 3}},
        arrival_s=100.0, stale_after_s=3.0)
    lines = table.splitlines()
    assert "| driver | degraded, then stopped | 30 | 1.0 |" in lines
    assert "| pilot | **STALE** (running) | 12 | 10.0 |" in lines
    assert "| imu | 99.5 | 10 | 1 | 2 |" in lines
    assert "| heartbeat | 0.0 | 3 | 0 | 0 |" in lines


def test_no_heartbeat_yet_is_said():
    table = health_summary({}, {}, {}, {}, {}, arrival_s=0.0, stale_after_s=3.0)
    assert "| (no heartbeat yet) | | | |" in table.splitlines()
