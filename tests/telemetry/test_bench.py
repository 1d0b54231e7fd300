"""The telemetry bench runs and accounts for every message (numbers are reported, not asserted)."""

from __future__ import annotations

import pytest

from lab.bench.telemetry import run_telemetry_bench


def _accounted(result: dict) -> None:
    assert result["drained"]
    assert result["log_errors"] == 0
    assert result["received_msgs"] + result["lost_in_transport"] == result["offered_msgs"]
    assert result["logged_msgs"] + result["dropped_msgs"] == result["received_msgs"]
    assert result["high_rate_streams"] == 8  # imu, truth, status, motors for two vehicles


@pytest.mark.timeout(60)
def test_bench_in_memory_accounts_for_every_message():
    result = run_telemetry_bench(duration_s=1.0, realtime=False)
    _accounted(result)
    assert result["offered_msgs"] > 1500


@pytest.mark.zenoh
@pytest.mark.timeout(60)
def test_bench_over_zenoh_accounts_for_every_message():
    result = run_telemetry_bench(duration_s=1.0, transport="zenoh")
    _accounted(result)
