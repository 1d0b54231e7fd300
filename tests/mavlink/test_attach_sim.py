"""`blimp mavlink` with no Zenoh flags attaches to a running `blimp sim` (its session file).

The sim flies its default script (its own pilot arms at t=0), so this test only watches: the
ground station sees the armed vehicle in ASSIST_TURN (the default) and reads its parameters.
Flying through MAVLink is tested on a sim without a pilot (test_bridge_sim.py): until the
controller follows one pilot at a time, a second pilot source would fight the script's.
"""

from __future__ import annotations

import time

import pytest

from tests.helpers.procs import BLIMP, free_port, spawn
from tests.mavlink.gcs import Gcs, mavlink

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(120)]


def test_the_bridge_finds_a_running_sim_with_no_flags(tmp_path, monkeypatch):
    monkeypatch.setenv("BLIMP_RUNTIME_DIR", str(tmp_path / "rt"))
    port = free_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    try:
        with spawn(*BLIMP, "sim", "--vehicle-id", "attach", "--no-telemetry", "--duration", "60",
                   cwd=tmp_path):
            deadline = time.monotonic() + 60
            while not (tmp_path / "rt" / "attach.json").exists():
                assert time.monotonic() < deadline, "no session file"
                time.sleep(0.2)
            with spawn(*BLIMP, "mavlink", "--vehicle", "attach=3",
                       "--mavlink", f"udpout:127.0.0.1:{port}") as bridge:
                try:
                    beat = gcs.wait_for("HEARTBEAT", lambda m: m.base_mode
                                        & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s=40)
                except AssertionError:
                    bridge.kill()
                    raise AssertionError(bridge.communicate(timeout=5)[0]) from None
                assert (beat.get_srcSystem(), beat.custom_mode) == (3, 102)  # ASSIST_TURN
                t = time.monotonic()
                gcs.conn.mav.param_request_read_send(3, 1, b"WIN_T", -1)
                assert gcs.wait_for("PARAM_VALUE", since=t).param_value == pytest.approx(0.2)
    finally:
        gcs.close()


def test_the_bridge_outlives_its_vehicle_and_attaches_to_the_next_session(tmp_path,
                                                                          monkeypatch):
    monkeypatch.setenv("BLIMP_RUNTIME_DIR", str(tmp_path / "rt"))
    session_file = tmp_path / "rt" / "again.json"
    port = free_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")

    def wait_file(pid: int) -> None:
        deadline = time.monotonic() + 60
        while not (session_file.exists() and f'"pid": {pid}' in session_file.read_text()):
            assert time.monotonic() < deadline, "no session file"
            time.sleep(0.2)

    try:
        with spawn(*BLIMP, "sim", "--vehicle-id", "again", "--no-telemetry", "--duration",
                   "60", cwd=tmp_path) as first:
            wait_file(first.pid)
            bridge_cm = spawn(*BLIMP, "mavlink", "--vehicle", "again=5",
                              "--mavlink", f"udpout:127.0.0.1:{port}")
            bridge = bridge_cm.__enter__()
            try:
                gcs.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == 5
                             and m.system_status != mavlink.MAV_STATE_UNINIT, timeout_s=40)
            except AssertionError:
                bridge.kill()
                raise AssertionError(bridge.communicate(timeout=5)[0]) from None
        try:
            # the first session is gone (killed): the bridge says so and keeps beating
            lost_at = time.monotonic()
            gcs.wait_for("STATUSTEXT", lambda m: "again lost" in m.text, timeout_s=15)
            gcs.wait_for("HEARTBEAT", lambda m: m.system_status == mavlink.MAV_STATE_UNINIT,
                         timeout_s=5, since=lost_at)
            with spawn(*BLIMP, "sim", "--vehicle-id", "again", "--no-telemetry", "--duration",
                       "60", cwd=tmp_path) as second:
                wait_file(second.pid)
                text = gcs.wait_for("STATUSTEXT", lambda m: "attached to session" in m.text,
                                    timeout_s=40, since=lost_at)
                assert f"pid {second.pid}" in text.text
                gcs.wait_for("STATUSTEXT", lambda m: "again back" in m.text, timeout_s=20,
                             since=lost_at)
                # the new session's own pilot arms it: seen through the same bridge
                gcs.wait_for("HEARTBEAT", lambda m: m.base_mode
                             & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
                             and m.system_status == mavlink.MAV_STATE_ACTIVE, timeout_s=20,
                             since=lost_at)
        finally:
            bridge_cm.__exit__(None, None, None)
    finally:
        gcs.close()
