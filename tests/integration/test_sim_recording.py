"""A recorded `blimp sim` session read back with Rerun's own reader matches what the bus carried."""

from __future__ import annotations

import numpy as np
import pytest

from dashboards.entities import ARRIVAL_TIME, entity_path
from dashboards.export import load_chunks, read_scalars, read_states
from schemas.topics import CONTROLLER_STATUS, HEARTBEAT, SIM_TRUTH
from tests.helpers.recorder import record_sim

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
VID = "rec"


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    rrd = tmp_path_factory.mktemp("sim") / "session.rrd"
    rec = record_sim(VID, "--lockstep", "--duration", "12", "--save", str(rrd))
    truths, statuses = rec.get("sim_truth"), rec.get("controller_status")
    return load_chunks(rrd), truths, statuses


@pytest.mark.timeout(120)
def test_recorded_attitude_matches_the_ground_truth(session):
    chunks, truths, _ = session
    by_stamp = {t.header.stamp_s: t for t in truths}
    for angle in ("roll", "pitch", "yaw"):
        times, values = read_scalars(chunks, entity_path(SIM_TRUTH, VID, "attitude", angle))
        assert len(times) > 1000
        matched = [
            (v, getattr(by_stamp[t], f"{angle}_rad"))
            for t, v in zip(times, values, strict=True)
            if t in by_stamp
        ]
        assert len(matched) > 1000
        recorded, sent = np.array(matched).T
        assert np.max(np.abs(recorded - sent)) < 1e-9
    _, pitch = read_scalars(chunks, entity_path(SIM_TRUTH, VID, "attitude", "pitch"))
    assert np.max(pitch) > 0.03, "the scripted surge pitched the blimp up"


@pytest.mark.timeout(120)
def test_recorded_window_phases_change_as_the_status_said(session):
    chunks, _, statuses = session
    recorded = read_states(chunks, entity_path(CONTROLLER_STATUS, VID, "window_phase"))
    expected: list[tuple[float, str]] = []
    for status in sorted(statuses, key=lambda s: (s.header.stamp_s, s.header.seq)):
        if not expected or expected[-1][1] != status.window_phase.value:
            expected.append((status.header.stamp_s, status.window_phase.value))
    assert {"idle", "balancing", "stabilising"} <= {s for _, s in recorded}
    assert len(recorded) > 20
    assert [s for _, s in recorded] == [s for _, s in expected]
    assert [t for t, _ in recorded] == pytest.approx([t for t, _ in expected], abs=1e-9)


@pytest.mark.timeout(120)
def test_every_services_heartbeat_is_recorded(session):
    chunks, _, _ = session
    for service in ("driver", "controller", "pilot", "telemetry"):
        states = read_states(
            chunks, f"{HEARTBEAT.key(VID, service=service)}/state", timeline=ARRIVAL_TIME
        )
        assert "running" in {s for _, s in states}, service
