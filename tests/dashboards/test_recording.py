"""Recording sinks: the headless default, a file plus a live viewer at once, replay commands."""

from __future__ import annotations

import time

import pytest

from dashboards.entities import EntityLogger, entity_path
from dashboards.export import read_scalars
from dashboards.recording import (
    ViewerOptions,
    default_save_path,
    has_display,
    open_recording,
    replay_argv,
    web_viewer_url,
)
from lab.screenshot import HeadlessViewer, renderer_problem
from lab.telemetry.synthetic import SyntheticVehicle
from schemas.topics import IMU


def test_display_detection_reads_x11_and_wayland():
    assert has_display({"DISPLAY": ":0"})
    assert has_display({"WAYLAND_DISPLAY": "wayland-0"})
    assert not has_display({})


def test_web_viewer_url_carries_the_grpc_url():
    assert web_viewer_url(9090, "rerun+http://127.0.0.1:9876/proxy") == (
        "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy")


def _log_some(live, n: int = 20) -> None:
    logger = EntityLogger(live.file_rec, live_rec=live.view_rec)
    v = SyntheticVehicle("b1")
    for k in range(n):
        logger.log("b1", IMU, v.imu(k * 0.01), arrival_s=1.7e9 + k * 0.01)
    logger.close()


def test_headless_default_records_to_a_file_and_says_how_to_view_it(tmp_path):
    lines: list[str] = []
    live = open_recording(ViewerOptions(save_dir=tmp_path), env={}, announce=lines.append)
    assert live.save_path is not None and live.save_path.parent == tmp_path
    assert live.web_url is None and live.sinks == [f"file {live.save_path}"]
    _log_some(live)
    live.close()
    assert any(f"blimp replay {live.save_path}" in line for line in lines)
    t, _ = read_scalars(live.save_path, entity_path(IMU, "b1", "gyro", "omega_z"))
    assert len(t) == 20


def test_default_save_path_is_timestamped(tmp_path):
    assert default_save_path(tmp_path, 0.0).name.startswith("blimp-19")


@pytest.mark.timeout(90)
@pytest.mark.skipif(renderer_problem() is not None,
                    reason=f"no headless viewer to connect to: {renderer_problem()}")
def test_file_and_live_viewer_sinks_together(tmp_path):
    from rerun.experimental import ViewerClient

    with HeadlessViewer((640, 360)) as viewer:
        viewer.client(timeout_s=30)
        save = tmp_path / "both.rrd"
        live = open_recording(ViewerOptions(save_path=save, connect_url=viewer.url, spawn=False),
                              env={}, announce=lambda _line: None)
        assert len(live.sinks) == 2
        _log_some(live)
        for rec in live.streams:
            rec.flush()
        client = ViewerClient.connect(viewer.url)
        deadline = time.monotonic() + 30
        # The live stream is sent every send period: wait for its data, not just the recording.
        while time.monotonic() < deadline and not any(
                "vehicle_time" in [tl.name for tl in r.timelines]
                for r in client.get_state().recordings):
            time.sleep(0.2)
        state = client.get_state()
        live.close()
    assert any("vehicle_time" in [tl.name for tl in r.timelines] for r in state.recordings)
    t, _ = read_scalars(save, entity_path(IMU, "b1", "gyro", "omega_x"))
    assert len(t) == 20


def test_replay_is_native_with_a_display_and_web_without(tmp_path):
    rrd = tmp_path / "x.rrd"
    native = replay_argv(rrd, env={"DISPLAY": ":0"})
    assert native[-1] == str(rrd) and "--serve-web" not in native
    web = replay_argv(rrd, env={}, web_port=9191, grpc_port=9192)
    assert web[1:] == ["--serve-web", "--web-viewer-port", "9191", "--port", "9192", str(rrd)]
