"""The live web view keeps up: real headless Chromium on `blimp sim --web`, lag measured.

Lag = vehicle time of the newest IMU sample on the bus minus the time the viewer's cursor
shows (read from the page, `lab.measure.viewer_state`; the viewer follows, so its cursor is
the newest data it has taken in), sampled every second for the whole session. This measures
what the viewer has ingested and put its cursor on, not the pixels; the paint follows the
cursor within a frame. The statistics start once the viewer is live (the first reading within
the budget: before it the page was starting, Wasm and software-WebGL shader compilation, while
the data queued); that warm-up is reported on its own. The 1 s budget is a speed figure, so it
is asserted only when asked for (`BLIMP_LAG_BUDGET_S=1`, as `make web-lag` does); the default
run checks that the view follows. `LAG_FIGURE=PNG` draws the README figure (+ .json of every
reading). `BLIMP_LAG_VIEWPORT=WxH` sets the page size (software WebGL costs per pixel).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from lab.measure.lag_session import draw, summary, watched_sim, write_record
from lab.measure.viewer_state import (
    CHROMIUM,
    CHROMIUM_ARGS,
    CRASHED_JS,
    STARTED_JS,
    VIEWER_STATE_JS,
    viewer_times,
)
from tests.helpers.procs import free_port

pytestmark = [pytest.mark.zenoh, pytest.mark.slow,
              pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="no chromium"),
              # A minute of session plus Chromium: run on its own (`make web-lag`), not in the
              # suite.
              pytest.mark.skipif(os.environ.get("BLIMP_LAG_TEST") != "1",
                                 reason="the web lag measurement runs with BLIMP_LAG_TEST=1")]
VID = "lag"
DEFAULT_VIEWPORT = "640x360"
"""Software WebGL costs CPU per pixel: at 1280x720 the dashboard draws <1 frame/s on a loaded
2-core machine, and a viewer cannot be within 1 s at 1 frame/s (README, "The dashboard")."""


@pytest.mark.timeout(420)
def test_web_viewer_follows_the_session_within_the_budget(tmp_path: Path):
    from playwright.sync_api import sync_playwright

    session_s = float(os.environ.get("BLIMP_LAG_SESSION_S", "60"))
    budget = os.environ.get("BLIMP_LAG_BUDGET_S")
    budget_s = float(budget or 1.0)
    width, height = (int(v) for v in
                     os.environ.get("BLIMP_LAG_VIEWPORT", DEFAULT_VIEWPORT).split("x"))
    web_port, grpc_port = free_port(), free_port()
    samples: list[tuple[float, float]] = []
    readings: list[dict[str, float | None]] = []  # every reading, for the note
    load_before = os.getloadavg()
    with watched_sim(tmp_path, VID, session_s, "--web",
                     "--telemetry-set", f"web_port={web_port}",
                     "--telemetry-set", f"grpc_port={grpc_port}") as session:
        url = session.output.find(r"web viewer: (\S+)", time.monotonic() + 90)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                        args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": width, "height": height})
                page.goto(url, wait_until="domcontentloaded", timeout=60_000)
                page.wait_for_function(STARTED_JS, timeout=120_000)
                while session.proc.poll() is None:
                    asked = time.monotonic()
                    state = bytes(page.evaluate(VIEWER_STATE_JS))
                    newest = session.newest_sample_s
                    cursor = viewer_times(state).cursor.get("vehicle_time")
                    readings.append({"page_answer_s": round(time.monotonic() - asked, 3),
                                     "newest_sample_s": newest,
                                     "cursor_s": None if cursor is None else cursor / 1e9})
                    if cursor is not None and newest == newest:  # not NaN
                        samples.append((newest, newest - cursor / 1e9))
                    time.sleep(max(0.0, 1.0 - (time.monotonic() - asked)))
                assert not page.evaluate(CRASHED_JS)
            finally:
                browser.close()
    out = session.output.text()
    report = summary(samples, budget_s) if samples else {}
    figure = os.environ.get("LAG_FIGURE")
    if figure:
        write_record(Path(figure).with_suffix(".json"), {
            "viewer": f"web viewer in headless Chromium {width}x{height} (software WebGL)",
            "session_s": session_s, "load_before": load_before, "load_after": os.getloadavg(),
            "summary": report, "readings": readings})
        if samples:
            draw(samples, Path(figure), budget_s, f"blimp sim --web, headless Chromium "
                 f"{width}x{height}: newest sample minus viewer cursor")
    assert session.proc.returncode == 0, out[-3000:]
    assert "FAILED" not in out
    # The view follows: many readings, the cursor moves on, and it is never ahead of the bus
    # (one IMU period of slack: the reading and the subscriber are not the same instant).
    print("web viewer lag samples:", json.dumps(samples))
    print("web viewer lag:", json.dumps(report))
    assert len(samples) >= 10, (readings[-5:], out[-2000:])
    assert samples[-1][0] - samples[0][0] > 5.0, samples
    lags = [lag for _, lag in samples]
    assert min(lags) > -0.05, lags
    if budget is not None:
        # Live for most of the session, and within the budget all the time once live.
        assert report.get("live_readings", 0) >= 0.5 * len(samples), report
        assert report["max_lag_s"] <= budget_s, report
