"""Telemetry stays bounded whatever the peers send: ids, vehicle count, queue, stop, SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time

import pytest
import rerun as rr

from schemas.common import Header
from schemas.imu import ImuSample
from schemas.topics import HEARTBEAT, IMU
from services.telemetry.config import TelemetryConfig
from services.telemetry.service import TelemetryPipeline, vehicle_of
from tests.helpers.procs import BLIMP, REPO, env, free_port


def _imu(seq: int) -> ImuSample:
    return ImuSample(header=Header(source="driver", seq=seq, stamp_s=seq * 0.01),
                     gyro_rad_s=(0, 0, 0), accel_m_s2=(0, 0, -9.81))


def _pipeline(tmp_path, **config) -> tuple[rr.RecordingStream, TelemetryPipeline]:
    rec = rr.RecordingStream("blimp-test")
    rec.set_sinks(rr.FileSink(str(tmp_path / "b.rrd"), write_footer=False))
    return rec, TelemetryPipeline(rec, TelemetryConfig(**config))


@pytest.mark.parametrize("key", ["blimp/*/imu", "blimp/**/imu", "blimp/A/imu", "blimp/a b/imu",
                                 "blimp/" + "x" * 40 + "/imu", "other/b1/imu", "blimp"])
def test_a_key_whose_vehicle_chunk_is_not_a_vehicle_id_is_rejected(key):
    assert vehicle_of(key) is None


def test_wildcard_and_invalid_keys_are_counted_and_make_no_vehicle(tmp_path):
    rec, pipeline = _pipeline(tmp_path)
    for key in ("blimp/*/imu", "blimp/A/imu", "blimp/b1/imu"):
        pipeline.offer(IMU, _imu(0), key)
    assert pipeline.counters()["rejected_keys"] == 2
    pipeline.start()
    assert pipeline.drain()
    pipeline.stop()
    assert pipeline.vehicles == ["b1"]
    rec.disconnect()


def test_vehicles_beyond_the_cap_are_counted_not_tracked(tmp_path):
    rec, pipeline = _pipeline(tmp_path, max_vehicles=4)
    for i in range(3000):
        pipeline.offer(IMU, _imu(i), IMU.key(f"v{i}"))
    pipeline.start()
    assert pipeline.drain()
    pipeline.stop()
    assert len(pipeline.vehicles) == 4
    assert pipeline.counters()["foreign_vehicles"] == 2996
    assert {cell[0] for cell in pipeline.received} == set(pipeline.vehicles)
    rec.disconnect()


def test_stop_with_a_full_queue_logs_for_the_drain_time_then_drops_and_counts(tmp_path):
    rec, pipeline = _pipeline(tmp_path, queue_size=20000, stop_drain_s=0.05)
    offered = sum(pipeline.offer(IMU, _imu(i), IMU.key("b1")) for i in range(20000))
    pipeline.start()
    pipeline.stop()
    logged = pipeline.logged.get(("b1", "imu"), 0)
    assert pipeline.dropped_on_stop > 0
    assert logged + pipeline.dropped_on_stop == offered == 20000
    rec.disconnect()


@pytest.mark.zenoh
@pytest.mark.timeout(120)
def test_telemetry_under_a_flood_of_invented_vehicles_exits_on_sigterm(tmp_path):
    """3,000 invented vehicle ids and wildcard keys at full speed, then SIGTERM: exit code 0
    (the exit time is reported by `blimp bench`, not asserted here)."""
    import zenoh

    from services.common.zenoh_config import ZenohSettings, build_config

    port = free_port()
    proc = subprocess.Popen(
        [*BLIMP, "telemetry", "--listen", f"tcp/127.0.0.1:{port}", "--save",
         str(tmp_path / "flood.rrd"), "--no-spawn"], stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, cwd=REPO, env=env(), start_new_session=True,
        stdin=subprocess.DEVNULL)
    try:
        config = build_config(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)))
        payload = _imu(1).model_dump_json().encode()
        with zenoh.open(config) as session:
            up = threading.Event()
            beats = session.declare_subscriber(HEARTBEAT.key("blimp1", service="telemetry"),
                                               lambda _sample: up.set())
            assert up.wait(60), "telemetry never sent a heartbeat"
            beats.undeclare()
            # Its subscriptions reach us: a publisher on an IMU key matches them (zenoh's own
            # matching status, an event; the heartbeat alone does not prove it).
            probe = session.declare_publisher("blimp/v0/imu")
            deadline = time.monotonic() + 30
            while not probe.matching_status.matching:
                assert time.monotonic() < deadline, "telemetry's IMU subscription never matched"
                time.sleep(0.01)
            probe.undeclare()
            for i in range(3000):
                session.put(f"blimp/v{i}/imu", payload)
                if i % 10 == 0:
                    session.put("blimp/*/imu", payload)
            proc.send_signal(signal.SIGTERM)
            out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate(timeout=10)
    assert proc.returncode == 0, out[-2000:]
    assert "Traceback" not in out
