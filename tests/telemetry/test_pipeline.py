"""Telemetry records what the bus carried: attitude, window phases, heartbeats, on their stamps."""

from __future__ import annotations

import math
import threading
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun as rr

from dashboards.entities import ARRIVAL_TIME, PILOT_TIME, body_path, entity_path, vehicle_path
from dashboards.export import (
    entities,
    load_chunks,
    read_component,
    read_scalars,
    read_states,
    read_transforms,
)
from dashboards.frames import euler_from_quat
from lab.telemetry.synthetic import (
    SERVICES,
    attitude_at,
    position_at,
    window_phase_at,
)
from schemas.common import Header
from schemas.imu import ImuSample
from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    SIM_TRUTH,
)
from services.common.memory_bus import MemoryBus
from services.common.runtime import ServiceRuntime
from services.telemetry import service
from services.telemetry.config import TelemetryConfig
from services.telemetry.service import TelemetryPipeline, vehicle_of
from tests.telemetry.recorded import DURATION_S, RATE_HZ, record_session

VIDS = ("blimp1", "blimp2")


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Any]]:
    path = tmp_path_factory.mktemp("telemetry") / "session.rrd"
    pipeline = record_session(path, VIDS)
    assert pipeline.log_errors == 0, pipeline.last_error
    assert sum(pipeline.dropped.values()) == 0
    return path, load_chunks(path)


def _rotate(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    x, y, z, w = q_xyzw
    u = np.array([x, y, z])
    return 2 * np.dot(u, v) * u + (w * w - np.dot(u, u)) * v + 2 * w * np.cross(u, v)


def test_body_pose_matches_the_truth_it_came_from(recording):
    _, chunks = recording
    for lane, vid in enumerate(VIDS):
        t, translation, quat = read_transforms(chunks, body_path(vid))
        truth_rows = ~np.isnan(translation[:, 0])
        assert truth_rows.sum() == int(DURATION_S * RATE_HZ) + 1
        for ti, p, q in zip(t[truth_rows], translation[truth_rows], quat[truth_rows], strict=True):
            roll, pitch, yaw = attitude_at(ti)
            assert euler_from_quat((q[3], q[0], q[1], q[2])) == pytest.approx(
                (roll, pitch, math.atan2(math.sin(yaw), math.cos(yaw))), abs=1e-5)
            assert p == pytest.approx(position_at(ti, lane), abs=1e-5)


def test_quaternion_convention_points_the_nose_where_yaw_and_pitch_say(recording):
    # Rerun's (x, y, z, w) applied to the body x axis (forward) gives the NED heading.
    _, chunks = recording
    t, translation, quat = read_transforms(chunks, body_path("blimp1"))
    for ti, q in list(zip(t, quat, strict=True))[::37]:
        _, pitch, yaw = attitude_at(ti)
        nose = _rotate(q, np.array([1.0, 0.0, 0.0]))
        expected = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw),
                             -math.sin(pitch)])  # nose up is -down in NED
        assert nose == pytest.approx(expected, abs=1e-5)


def test_attitude_and_rate_scalars_are_on_the_sample_stamps(recording):
    _, chunks = recording
    t, pitch = read_scalars(chunks, entity_path(SIM_TRUTH, "blimp1", "attitude", "pitch"))
    assert len(t) == int(DURATION_S * RATE_HZ) + 1
    assert t == pytest.approx(np.arange(len(t)) / RATE_HZ, abs=1e-9)
    assert pitch == pytest.approx([attitude_at(ti)[1] for ti in t], abs=1e-9)
    t_imu, imu_pitch = read_scalars(chunks, entity_path(IMU, "blimp1", "attitude", "pitch"))
    assert imu_pitch == pytest.approx([attitude_at(ti)[1] for ti in t_imu], abs=1e-6)
    _, omega_z = read_scalars(chunks, entity_path(IMU, "blimp1", "gyro", "omega_z"))
    assert omega_z == pytest.approx(0.4)


def test_window_phases_change_as_the_status_said(recording):
    _, chunks = recording
    states = read_states(chunks, entity_path(CONTROLLER_STATUS, "blimp1", "window_phase"))
    expected: list[tuple[float, str]] = []
    for k in range(int(DURATION_S * RATE_HZ) + 1):
        t = k / RATE_HZ
        phase = window_phase_at(t)[0].value
        if not expected or expected[-1][1] != phase:
            expected.append((t, phase))
    assert [s for _, s in states] == [s for _, s in expected]
    assert [t for t, _ in states] == pytest.approx([t for t, _ in expected], abs=1e-9)
    assert {"idle", "balancing", "stabilising"} <= {s for _, s in states}


def test_mode_and_arming_are_logged_on_change_with_an_event(recording):
    _, chunks = recording
    flight_mode = entity_path(CONTROLLER_STATUS, "blimp1", "flight_mode")
    assert [s for _, s in read_states(chunks, flight_mode)] == ["assist"]
    assert [s for _, s in read_states(chunks, entity_path(CONTROLLER_STATUS, "blimp1", "arming"))
            ] == ["disarmed", "armed"]
    _, rows = read_component(chunks, entity_path(CONTROLLER_STATUS, "blimp1", "events"),
                             "TextLog:text")
    texts = [r[0] for r in rows]
    assert "arming: disarmed -> armed" in texts


def test_every_services_heartbeat_is_present(recording):
    _, chunks = recording
    for vid in VIDS:
        for svc in SERVICES:
            base = HEARTBEAT.key(vid, service=svc)
            states = read_states(chunks, f"{base}/state", timeline=ARRIVAL_TIME)
            assert [s for _, s in states] == ["starting", "running"], (vid, svc)
            t, uptime = read_scalars(chunks, f"{base}/uptime_s", timeline=ARRIVAL_TIME)
            assert len(t) == int(DURATION_S) + 1
            t, counter = read_scalars(chunks, f"{base}/counters/imu/received", ARRIVAL_TIME)
            assert counter[-1] == pytest.approx(DURATION_S * 200)


def test_pilot_commands_are_on_their_own_clock_and_on_arrival(recording):
    _, chunks = recording
    surge_entity = entity_path(PILOT_COMMAND, "blimp1", "surge")
    t, surge = read_scalars(chunks, surge_entity, timeline=PILOT_TIME)
    assert t[0] == pytest.approx(1000.0) and len(t) == int(DURATION_S * 50) + 1
    assert surge == pytest.approx(0.5)
    t_arrival, _ = read_scalars(chunks, surge_entity, timeline=ARRIVAL_TIME)
    assert len(t_arrival) == len(t)


def test_telemetry_health_summary_and_rates_are_logged(recording):
    _, chunks = recording
    _, docs = read_component(chunks, vehicle_path("blimp1", "telemetry", "summary"),
                             "TextDocument:text", timeline=ARRIVAL_TIME)
    assert docs, "no health summary"
    last = docs[-1][0]
    for svc in SERVICES:
        assert f"| {svc} | running |" in last
    assert "| imu |" in last
    t, _ = read_scalars(chunks, vehicle_path("blimp1", "telemetry", "rate_hz", "imu"),
                        timeline=ARRIVAL_TIME)
    assert len(t) >= 1


def test_entity_paths_mirror_the_key_expressions(recording):
    _, chunks = recording
    keyed = [t.key(vid) for t in (IMU, SIM_TRUTH, CONTROLLER_STATUS, MOTOR_COMMAND, PILOT_COMMAND)
             for vid in VIDS]
    keyed += [HEARTBEAT.key(vid, service=s) for vid in VIDS for s in SERVICES]
    beside = [vehicle_path(vid, part) for vid in VIDS for part in ("body", "trail", "telemetry")]
    for entity in entities(chunks):
        path = entity.lstrip("/")
        if not path.startswith("blimp/"):
            assert path in ("", "world/rings/target") or path.startswith("world/"), path
            continue
        assert any(path == k or path.startswith(k + "/") for k in keyed + beside), path


def test_vehicle_of_reads_the_id_chunk():
    assert vehicle_of(IMU.key("b7")) == "b7"
    assert vehicle_of("other/b7/imu") is None


def test_a_full_queue_drops_and_counts_instead_of_blocking(tmp_path):
    rec = rr.RecordingStream("blimp-test")
    rec.set_sinks(rr.FileSink(str(tmp_path / "q.rrd")))
    pipeline = TelemetryPipeline(rec, TelemetryConfig(queue_size=100))
    bus = MemoryBus("v1")
    pipeline.subscribe(bus)  # worker not started: nothing drains
    publisher = bus.publisher(IMU)
    for seq in range(150):
        publisher.put(ImuSample(header=Header(source="driver", seq=seq, stamp_s=seq * 0.01),
                                gyro_rad_s=(0, 0, 0), accel_m_s2=(0, 0, -9.81)))
    assert pipeline.dropped[("v1", "imu")] == 50
    assert pipeline.counters()["imu.dropped"] == 50
    pipeline.start()
    assert pipeline.drain()
    pipeline.stop()
    assert pipeline.logged[("v1", "imu")] == 100
    rec.disconnect()


def test_rejected_payloads_are_counted_in_the_health_summary(tmp_path):
    path = tmp_path / "r.rrd"
    rec = rr.RecordingStream("blimp-test")
    rec.set_sinks(rr.FileSink(str(path)))
    bus = MemoryBus("v1")
    pipeline = TelemetryPipeline(rec, TelemetryConfig(health_period_s=0.05))
    pipeline.subscribe(bus)
    pipeline.start()
    bus.put_raw(IMU.key("v1"), b'{"header": {"source": "driver"}}')
    bus.put_raw(IMU.key("v1"), b"not json")
    bus.publisher(IMU).put(ImuSample(header=Header(source="driver", seq=0, stamp_s=0.0),
                                     gyro_rad_s=(0, 0, 0), accel_m_s2=(0, 0, -9.81)))
    assert pipeline.drain()
    pipeline.stop()
    rec.flush()
    rec.disconnect()
    assert bus.stats.topics["imu"].rejected == 2
    _, docs = read_component(path, vehicle_path("v1", "telemetry", "summary"),
                             "TextDocument:text", timeline=ARRIVAL_TIME)
    assert "| imu | " in docs[-1][0] and "| 1 | 0 | 2 |" in docs[-1][0]


@pytest.mark.timeout(60)
def test_run_records_until_stopped_with_its_own_heartbeat(tmp_path):
    path = tmp_path / "run.rrd"
    hub: dict[str, list[Any]] = defaultdict(list)
    bus = MemoryBus("blimp1", hub)
    runtime = ServiceRuntime(bus, "telemetry", heartbeat_period_s=0.2)
    config = TelemetryConfig(vehicle_id="blimp1", vehicles=("*",), save_path=path, spawn=False,
                             flush_interval_s=0.05, health_period_s=0.2)
    lines: list[str] = []
    done = threading.Event()

    def publish() -> None:
        driver = MemoryBus("blimp1", hub).publisher(IMU)
        seq = 0
        while not done.wait(0.01):
            driver.put(ImuSample(header=Header(source="driver", seq=seq, stamp_s=seq * 0.01),
                                 gyro_rad_s=(0, 0, 0.1), accel_m_s2=(0, 0, -9.81)))
            seq += 1
            if seq == 50:
                runtime.stop.set()

    feeder = threading.Thread(target=publish, daemon=True)
    feeder.start()
    try:
        assert service.run(config, bus, runtime, announce=lines.append) == 0
    finally:
        done.set()
        feeder.join(5)
    assert any("blimp replay" in line for line in lines)
    chunks = load_chunks(path)
    states = read_states(chunks, HEARTBEAT.key("blimp1", service="telemetry") + "/state",
                         timeline=ARRIVAL_TIME)
    assert [s for _, s in states][-1] == "stopping"
    assert "running" in [s for _, s in states]
    t, _ = read_scalars(chunks, entity_path(IMU, "blimp1", "gyro", "omega_z"))
    assert len(t) >= 40
