"""The native viewer keeps up: headless `rerun` on `blimp sim --rerun-connect`, lag measured.

The native viewer is Rerun's own binary; here it runs `--headless` (no X server on this machine:
it renders the same UI off-screen with the software Vulkan driver, as `make screenshot` does).
Lag = newest IMU sample on the bus minus the viewer's cursor, read every second with
`rerun.experimental.ViewerClient.get_state()` (the recording's `current_time` on
`vehicle_time`, and the timeline's range). Opt-in like the web test (`BLIMP_LAG_TEST=1`, run by
`make native-lag`); the 1 s budget is asserted only with `BLIMP_LAG_BUDGET_S`.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from lab.measure.lag_session import draw, summary, watched_sim, write_record
from lab.screenshot import HeadlessViewer, renderer_problem

pytestmark = [pytest.mark.zenoh, pytest.mark.slow,
              pytest.mark.skipif(renderer_problem() is not None,
                                 reason=f"no headless viewer: {renderer_problem()}"),
              pytest.mark.skipif(os.environ.get("BLIMP_LAG_TEST") != "1",
                                 reason="the viewer lag measurement runs with BLIMP_LAG_TEST=1")]
VID = "nlag"


def _cursor_s(client: object) -> tuple[float | None, float | None]:
    """(cursor on vehicle_time, end of the vehicle_time range), s, of the viewer's recording."""
    state = client.get_state()  # type: ignore[attr-defined]
    for rec in state.recordings:
        ends = [tl.end for tl in rec.timelines if tl.name == "vehicle_time" and tl.end is not None]
        if not ends:
            continue
        cursor = rec.current_time if rec.current_timeline == "vehicle_time" else None
        return (None if cursor is None else cursor / 1e9), ends[0] / 1e9
    return None, None


@pytest.mark.timeout(420)
def test_native_viewer_follows_the_session_within_the_budget(tmp_path: Path):
    session_s = float(os.environ.get("BLIMP_LAG_SESSION_S", "60"))
    budget = os.environ.get("BLIMP_LAG_BUDGET_S")
    budget_s = float(budget or 1.0)
    size = tuple(int(v) for v in os.environ.get("BLIMP_LAG_VIEWPORT", "1280x720").split("x"))
    samples: list[tuple[float, float]] = []
    readings: list[dict[str, float | None]] = []
    with HeadlessViewer(size) as viewer:  # type: ignore[arg-type]
        client = viewer.client(timeout_s=60)
        with watched_sim(tmp_path, VID, session_s, "--rerun-connect", viewer.url) as session:
            while session.proc.poll() is None:
                asked = time.monotonic()
                cursor, data_end = _cursor_s(client)
                newest = session.newest_sample_s
                readings.append({"answer_s": round(time.monotonic() - asked, 3),
                                 "newest_sample_s": newest, "cursor_s": cursor,
                                 "data_end_s": data_end})
                if cursor is not None and newest == newest:  # not NaN
                    samples.append((newest, newest - cursor))
                time.sleep(max(0.0, 1.0 - (time.monotonic() - asked)))
        out = session.output.text()
    report = summary(samples, budget_s) if samples else {}
    figure = os.environ.get("LAG_FIGURE")
    if figure:
        write_record(Path(figure).with_suffix(".json"), {
            "viewer": f"native rerun --headless {size[0]}x{size[1]}", "session_s": session_s,
            "load": os.getloadavg(), "summary": report, "readings": readings})
        if samples:
            draw(samples, Path(figure), budget_s, "blimp sim --rerun-connect, headless native "
                 "viewer: newest sample minus viewer cursor")
    assert session.proc.returncode == 0, out[-3000:]
    assert "FAILED" not in out
    print("native viewer lag:", json.dumps(report))
    assert len(samples) >= 10, (readings[-5:], out[-2000:])
    lags = [lag for _, lag in samples]
    assert min(lags) > -0.05, lags
    assert samples[-1][0] - samples[0][0] > 5.0, samples
    if budget is not None:
        assert report.get("live_readings", 0) >= 0.8 * len(samples), report
        assert report["max_lag_s"] <= budget_s, report
