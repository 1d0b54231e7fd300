"""Recording loss is visible: `blimp sim` recording onto a sink whose every write fails
(`/dev/full`: ENOSPC, what a full disk returns). Over real processes: telemetry's heartbeat counts
the failed writes and the lost bytes and says DEGRADED while the flight goes on (motor commands
keep coming after the first failure); the health summary's first line says RECORDING FAILING;
the session ends saying the recording is incomplete."""

from __future__ import annotations

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import pytest

from dashboards.health import health_summary
from dashboards.rrd_writer import WriterHealth
from schemas.topics import HEARTBEAT, MOTOR_COMMAND
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from services.telemetry.service import recording_line
from tests.helpers.procs import BLIMP

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
VID = "fullrec"


def test_the_health_summary_leads_with_a_failing_recording():
    failing = WriterHealth(written_bytes=0, write_errors=3, lost_bytes=5000,
                           last_error="No space left on device (/dev/full)")
    text = health_summary({}, {}, {}, {}, {}, 0.0, 3.0, recording_line(lambda: failing))
    assert text.splitlines()[0].startswith("**RECORDING FAILING**: 3 failed writes, 5000 bytes")
    fine = WriterHealth(2_000_000, 0, 0, None)
    assert recording_line(lambda: fine) == "recording: 2.0 MB written, no write error"
    assert recording_line(None) is None


@pytest.mark.timeout(180)
@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full here")
def test_recording_onto_a_full_disk_is_counted_at_once_and_the_flight_goes_on(tmp_path):
    runtime = tmp_path / "rt"
    env = {**os.environ, "BLIMP_RUNTIME_DIR": str(runtime), "PYTHONUNBUFFERED": "1",
           "RERUN_ANALYTICS": "0"}
    env.pop("BLIMP_KEYS", None)
    hold = tmp_path / "hold.txt"
    hold.write_text("0.0 0 0 0 0 arm\n1.0 0.3 0 0 0\n300.0 end\n")
    proc = subprocess.Popen([*BLIMP, "sim", "--duration", "25", "--vehicle-id", VID,
                             "--save", "/dev/full", "--pilot", f"script:{hold}"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            stdin=subprocess.DEVNULL)
    lock = threading.Lock()
    seen: dict[str, object] = {"first_error_s": None, "motors_after": 0, "beat": None}

    def on_beat(message, key: str) -> None:
        if not key.endswith("/telemetry"):
            return
        with lock:
            if message.counters.get("recording.write_errors", 0):
                if seen["first_error_s"] is None:
                    seen["first_error_s"] = time.monotonic()
                if seen["beat"] is None and message.state.value == "degraded":
                    seen["beat"] = message

    def on_motor(_message, _key: str) -> None:
        with lock:
            if seen["first_error_s"] is not None:
                seen["motors_after"] += 1  # type: ignore[operator]

    try:
        session = runtime / f"{VID}.json"
        deadline = time.monotonic() + 60
        while not session.is_file():
            assert proc.poll() is None, proc.stdout.read()[-2000:]
            assert time.monotonic() < deadline, "no session file"
            time.sleep(0.1)
        endpoints = tuple(json.loads(session.read_text())["endpoints"])
        settings = ZenohSettings(connect=endpoints)
        with ZenohBus(build_config(settings), VID) as bus:
            bus.subscribe(HEARTBEAT, on_beat)
            bus.subscribe(MOTOR_COMMAND, on_motor)
            deadline = time.monotonic() + 90
            while True:
                with lock:
                    if seen["beat"] is not None and seen["motors_after"] >= 200:  # type: ignore[operator]
                        break
                assert proc.poll() is None, proc.stdout.read()[-3000:]
                assert time.monotonic() < deadline, f"not seen: {seen}"
                time.sleep(0.1)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 2)
        out = proc.communicate(timeout=60)[0]
    beat = seen["beat"]
    counters = beat.counters  # type: ignore[attr-defined]
    # DEGRADED from telemetry's first heartbeats on (not at the next 1 s period, not at the end)
    assert beat.header.seq <= 3, beat  # type: ignore[attr-defined]
    assert counters["recording.written_bytes"] == 0
    assert counters["recording.lost_bytes"] > 0
    assert "INCOMPLETE" in out and "No space left on device" in out, out[-3000:]
    print(f"\n[recording loss] /dev/full: telemetry DEGRADED from heartbeat #{beat.header.seq}: "
          f"{counters['recording.write_errors']} failed writes, "
          f"{counters['recording.lost_bytes']} bytes lost; {seen['motors_after']} motor "
          f"commands after it; load {os.getloadavg()[0]:.1f}")
