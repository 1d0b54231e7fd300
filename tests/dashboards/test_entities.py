"""The logging map: conversions, entity paths from the key table, states only on change."""

from __future__ import annotations

import math

import pytest
import rerun as rr

from dashboards.entities import (
    ENTITY_TABLE,
    LOGGED_TOPICS,
    EntityLogger,
    body_path,
    entity_path,
    log_message,
    log_ring,
    logger_for,
    ring_path,
)
from dashboards.export import entities, read_component, read_scalars, read_states
from dashboards.frames import euler_from_quat, quat_from_euler, quat_wxyz_to_xyzw
from lab.telemetry.synthetic import SyntheticVehicle
from schemas import MESSAGE_MODELS
from schemas.topics import CONTROLLER_STATUS, IMU


@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (0.1, -0.2, 0.3), (-0.5, 0.4, -2.9),
                                    (0.0, 1.2, 1.0)])
def test_euler_and_quaternion_round_trip(angles):
    q = quat_from_euler(*angles)
    assert sum(c * c for c in q) == pytest.approx(1.0)
    assert euler_from_quat(q) == pytest.approx(angles, abs=1e-12)


def test_rerun_quaternion_order_is_xyzw():
    assert quat_wxyz_to_xyzw((1.0, 0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0, 1.0)
    w, x, y, z = quat_from_euler(0.0, 0.0, math.pi / 2)
    assert quat_wxyz_to_xyzw((w, x, y, z)) == (x, y, z, w)


def test_every_message_model_with_a_topic_has_a_mapping():
    mapped = {t.model for t in LOGGED_TOPICS}
    for model in MESSAGE_MODELS:
        if model.__name__.startswith("Param"):
            continue  # the parameter protocol is a query, not a stream to plot
        assert model in mapped, model.__name__
    assert {t for t, _, _ in ENTITY_TABLE} == set(LOGGED_TOPICS)


def test_entity_path_is_the_key_plus_the_field():
    assert entity_path(IMU, "b1", "gyro", "omega_z") == IMU.key("b1") + "/gyro/omega_z"
    assert entity_path(CONTROLLER_STATUS, "b1", "window_phase").endswith(
        "/controller/status/window_phase")


def _recording(tmp_path):
    path = tmp_path / "e.rrd"
    rec = rr.RecordingStream("blimp-test")
    rec.set_sinks(rr.FileSink(str(path)))
    return rec, path


def test_states_are_logged_only_when_they_change(tmp_path):
    rec, path = _recording(tmp_path)
    logger = EntityLogger(rec)
    v = SyntheticVehicle("b1")
    for k in range(200):  # 2 s at 100 Hz: windows cycle every 0.6 s
        logger.log("b1", CONTROLLER_STATUS, v.status(k / 100), arrival_s=1.7e9 + k / 100)
    logger.flush()
    rec.disconnect()
    phases = read_states(path, entity_path(CONTROLLER_STATUS, "b1", "window_phase"))
    assert len(phases) < 20
    assert all(a[1] != b[1] for a, b in zip(phases, phases[1:], strict=False))
    t, pitch = read_scalars(path, entity_path(CONTROLLER_STATUS, "b1", "pitch_rad"))
    assert len(t) == 200


def test_log_message_is_immediate_and_shares_one_logger_per_recording(tmp_path):
    rec, path = _recording(tmp_path)
    v = SyntheticVehicle("b1")
    log_message(rec, "b1", IMU, v.imu(0.0), arrival_s=1.7e9)
    log_message(rec, "b1", IMU, v.imu(0.01), arrival_s=1.7e9 + 0.01)
    assert logger_for(rec).messages_logged == 2
    rec.disconnect()
    t, _ = read_scalars(path, entity_path(IMU, "b1", "gyro", "omega_x"))
    assert list(t) == pytest.approx([0.0, 0.01])
    t, q = read_component(path, body_path("b1"), "Transform3D:quaternion")
    assert len(t) == 2  # attitude-only pose from the IMU while no truth is seen


def test_unknown_message_types_are_refused(tmp_path):
    rec, _ = _recording(tmp_path)
    with pytest.raises(TypeError):
        EntityLogger(rec).log("b1", IMU, object())
    rec.disconnect()


def test_ring_and_static_geometry(tmp_path):
    rec, path = _recording(tmp_path)
    assert log_ring(rec, (2.0, 0.0, -1.0), 0.5, name="gate") == ring_path("gate")
    logger = EntityLogger(rec)
    logger.log("b1", IMU, SyntheticVehicle("b1").imu(0.0), arrival_s=1.7e9)
    logger.flush()
    rec.disconnect()
    found = entities(path)
    for part in ("envelope", "gondola", "thrusters", "axes"):
        assert "/" + body_path("b1") + "/" + part in found
    assert "/" + ring_path("gate") in found
