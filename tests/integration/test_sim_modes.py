"""`blimp sim --flight-mode MODE` flies each flight mode end to end over Zenoh."""

from __future__ import annotations

import pytest

from schemas.common import WindowPhase
from tests.helpers.recorder import record_sim

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("mode", ["assist", "assist_rate", "assist_turn", "manual", "continuous"])
def test_each_mode_flies(mode):
    rec = record_sim("modes", "--lockstep", "--duration", "9", "--flight-mode", mode,
                     "--no-telemetry")
    statuses, truths = rec.get("controller_status"), rec.get("sim_truth")
    armed = [s for s in statuses if s.motors_live]
    assert armed and {s.flight_mode.value for s in armed} == {mode}
    assert truths[-1].position_m[0] > 0.5, "the scripted surge moved the blimp forward"
    phases = {s.window_phase for s in armed}
    if mode in ("assist", "assist_rate", "assist_turn"):
        assert {WindowPhase.BALANCING, WindowPhase.STABILISING} <= phases
    else:
        assert phases == {WindowPhase.IDLE}
