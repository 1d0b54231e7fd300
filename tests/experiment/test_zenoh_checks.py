"""A Zenoh lockstep flight that is not the deterministic one is refused, not recorded."""

from __future__ import annotations

import numpy as np
import pytest

from lab.experiment.crossing import CrossingConfig
from lab.experiment.crossing_zenoh import LockstepDivergence, check_zenoh_recording

CONFIG = CrossingConfig()
PERIOD = 1.0 / CONFIG.imu_rate_hz


def _times(n: int) -> np.ndarray:
    return np.arange(n) * PERIOD


def test_a_complete_flight_passes():
    t = _times(int(round(3.0 / PERIOD)) + 1)
    check_zenoh_recording("f", CONFIG, list(t), 3, 0, t, passed_t_s=3.0 - CONFIG.stop_after_pass_s)


@pytest.mark.parametrize("heartbeats,waits,fragment", [
    (0, 0, "no controller heartbeat"),
    (2, 1, "stale pilot command"),
])
def test_controller_counters_are_checked(heartbeats, waits, fragment):
    with pytest.raises(LockstepDivergence, match=fragment):
        check_zenoh_recording("f", CONFIG, [0.0, PERIOD], heartbeats, waits)


def test_no_sample_at_all_is_refused():
    with pytest.raises(LockstepDivergence, match="no complete sample"):
        check_zenoh_recording("f", CONFIG, [], 1, 0)


def test_a_gap_or_a_late_start_is_refused():
    t = _times(300)
    gap = np.delete(t, 120)
    with pytest.raises(LockstepDivergence, match="1 sample"):
        check_zenoh_recording("f", CONFIG, list(gap), 1, 0, gap, passed_t_s=1.0)
    late = t[5:]
    with pytest.raises(LockstepDivergence, match="missing"):
        check_zenoh_recording("f", CONFIG, list(late), 1, 0, late, passed_t_s=1.0)


def test_a_recording_that_ends_early_is_refused():
    t = _times(100)  # ends at 0.99 s
    with pytest.raises(LockstepDivergence, match="ends at"):
        check_zenoh_recording("f", CONFIG, list(t), 1, 0, t, passed_t_s=5.0)
