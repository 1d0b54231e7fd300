"""Lockstep over real Zenoh processes: the same seed and script give bit-identical IMU streams."""

from __future__ import annotations

import pytest

from tests.helpers.recorder import record_sim

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]


def _lockstep_imu(seed: int, duration_s: float = 8.0) -> list[tuple]:
    rec = record_sim("lock", "--lockstep", "--duration", str(duration_s), "--seed", str(seed),
                     "--no-telemetry", timeout_s=60)
    samples = rec.get("imu")
    by_stamp: dict[float, tuple] = {}
    for s in samples:  # a lockstep retry re-sends a sample with the same stamp and content
        by_stamp.setdefault(
            s.header.stamp_s, (s.header.stamp_s, s.gyro_rad_s, s.accel_m_s2, s.attitude)
        )
    return [by_stamp[k] for k in sorted(by_stamp)]


@pytest.mark.timeout(150)
def test_lockstep_is_deterministic():
    first, second = _lockstep_imu(seed=7), _lockstep_imu(seed=7)
    assert len(first) >= 790, len(
        first
    )  # 8 s at 100 Hz, all samples (the subscriber may join late)
    n = min(len(first), len(second))
    assert first[-n:] == second[-n:]
    # The flight actually moved: the script's forward surge shows in the pitch rate.
    assert max(abs(s[1][1]) for s in first) > 0.01
