"""One short crossing flight over real Zenoh processes agrees with the in-process flight."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from schemas.common import Mode
from services.experiment.crossing import CrossingConfig, run_flight_in_process, run_flight_zenoh
from services.experiment.metrics import run_metrics

pytestmark = [pytest.mark.zenoh]

FIELDS = ("t", "position", "yaw", "rate", "velocity_body", "sticks", "armed", "phase",
          "window_count", "stabiliser_torque", "throttle", "manual_throttle", "gyro")


@pytest.mark.timeout(120)
def test_zenoh_flight_is_bit_identical_to_in_process():
    cfg = CrossingConfig(participants=(2,), seeds=1, max_flight_s=6.0, zenoh_timeout_s=90.0)
    local = run_flight_in_process(cfg, 2, Mode.ASSIST, 1)
    remote = run_flight_zenoh(cfg, 2, Mode.ASSIST, 1)
    assert remote.extra["first_stamp_s"] == 0.0
    assert len(remote) == len(local) == 601
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(remote, name), getattr(local, name), err_msg=name)
    a, b = asdict(run_metrics(local)), asdict(run_metrics(remote))
    a.pop("transport"), b.pop("transport")
    assert a == b
