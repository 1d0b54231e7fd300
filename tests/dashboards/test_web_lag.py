"""The live web view keeps up: real headless Chromium on `blimp sim --web`, lag measured.

Lag = vehicle time of the newest IMU sample on the bus (a Zenoh subscriber that found the
session through its session file) minus the time the viewer's cursor shows (read from the
page, `tests.helpers.viewer_state`), sampled every second for the whole session. This measures
what the viewer has ingested and put its cursor on, not the pixels; the paint follows the
cursor within a frame. The 1 s budget is a speed figure, so it is asserted only when asked for
(`BLIMP_LAG_BUDGET_S=1`, as `make web-lag` does); the default run checks that the view follows.
`LAG_FIGURE=PNG` draws the README figure.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from schemas.topics import IMU
from tests.dashboards.test_web_viewer import CHROMIUM, CHROMIUM_ARGS, CRASHED_JS, STARTED_JS
from tests.helpers.procs import BLIMP, env, free_port
from tests.helpers.viewer_state import VIEWER_STATE_JS, viewer_times

pytestmark = [pytest.mark.zenoh, pytest.mark.slow,
              pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="no chromium"),
              # A minute of session plus Chromium: run on its own (`make web-lag`), not in the
              # suite; on a loaded 2-core machine it shows the viewer falling behind.
              pytest.mark.skipif(os.environ.get("BLIMP_LAG_TEST") != "1",
                                 reason="the web lag measurement runs with BLIMP_LAG_TEST=1")]
VID = "lag"


class _Output:
    """The sim's output, read on a thread so its pipe never fills."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen[str]) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            self.lines.append(line)

    def find(self, pattern: str, deadline: float) -> str:
        while time.monotonic() < deadline:
            for line in list(self.lines):
                found = re.search(pattern, line)
                if found:
                    return found.group(1)
            time.sleep(0.2)
        raise AssertionError(f"{pattern!r} not in the output:\n{''.join(self.lines[-40:])}")


def _draw(samples: list[tuple[float, float]], path: Path, budget_s: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, lag = zip(*samples, strict=True)
    fig, ax = plt.subplots(figsize=(7, 2.6), dpi=110)
    ax.plot(t, lag, marker=".", lw=1, label="web viewer lag")
    ax.axhline(budget_s, color="tab:red", ls="--", lw=1, label=f"{budget_s:g} s budget")
    ax.set_xlabel("vehicle time of the newest sample (s)")
    ax.set_ylabel("lag (s)")
    ax.set_ylim(bottom=min(0.0, min(lag)), top=max(budget_s * 1.5, max(lag) * 1.1))
    ax.set_title("blimp sim --web in headless Chromium: newest sample minus viewer cursor")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


@pytest.mark.timeout(420)
def test_web_viewer_follows_the_session_within_the_budget(tmp_path: Path):
    from playwright.sync_api import sync_playwright

    from services.common.bus import ZenohBus
    from services.common.zenoh_config import ZenohSettings, build_config
    from services.session import find_session

    session_s = float(os.environ.get("BLIMP_LAG_SESSION_S", "60"))
    budget = os.environ.get("BLIMP_LAG_BUDGET_S")
    runtime = tmp_path / "rt"
    web_port, grpc_port = free_port(), free_port()
    run_env = {**env(), "BLIMP_RUNTIME_DIR": str(runtime)}
    proc = subprocess.Popen(
        [*BLIMP, "sim", "--web", "--vehicle-id", VID, "--duration", f"{session_s:g}",
         "--pilot", "synthetic:1", "--pilot-set", "exit_when_done=false",
         "--telemetry-set", f"web_port={web_port}", "--telemetry-set", f"grpc_port={grpc_port}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env=run_env,
        start_new_session=True, stdin=subprocess.DEVNULL)
    output = _Output(proc)
    samples: list[tuple[float, float]] = []
    cursor_seen: list[float] = []
    readings: list[dict[str, float | None]] = []  # every reading, for the note
    try:
        url = output.find(r"web viewer: (\S+)", time.monotonic() + 90)
        os.environ["BLIMP_RUNTIME_DIR"] = str(runtime)  # find_session reads it at call time
        try:
            info = find_session(VID)
        finally:
            del os.environ["BLIMP_RUNTIME_DIR"]
        assert info is not None, "blimp sim wrote no session file"
        newest = {"t": float("nan")}
        settings = ZenohSettings(connect=info.endpoints)
        with ZenohBus(build_config(settings), VID) as bus:
            bus.subscribe(IMU, lambda m, _k: newest.__setitem__("t", m.header.stamp_s))
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                            args=CHROMIUM_ARGS)
                try:
                    page = browser.new_page(viewport={"width": 1280, "height": 720})
                    page.goto(url, wait_until="domcontentloaded", timeout=60_000)
                    page.wait_for_function(STARTED_JS, timeout=120_000)
                    while proc.poll() is None:
                        asked = time.monotonic()
                        state = bytes(page.evaluate(VIEWER_STATE_JS))
                        sample_t = newest["t"]
                        cursor = viewer_times(state).cursor.get("vehicle_time")
                        readings.append({"page_answer_s": round(time.monotonic() - asked, 3),
                                         "newest_sample_s": sample_t,
                                         "cursor_s": None if cursor is None else cursor / 1e9})
                        if cursor is not None and sample_t == sample_t:  # not NaN
                            cursor_s = cursor / 1e9
                            cursor_seen.append(cursor_s)
                            samples.append((sample_t, sample_t - cursor_s))
                        time.sleep(1.0)
                    assert not page.evaluate(CRASHED_JS)
                finally:
                    browser.close()
        proc.wait(60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    out = "".join(output.lines)
    figure = os.environ.get("LAG_FIGURE")
    if figure:
        Path(figure).parent.mkdir(parents=True, exist_ok=True)
        Path(figure).with_suffix(".json").write_text(json.dumps(
            {"session_s": session_s, "readings": readings}, indent=1) + "\n")
        if samples:
            _draw(samples, Path(figure), float(budget or 1.0))
    assert proc.returncode == 0, out[-3000:]
    assert "FAILED" not in out
    # The view follows: many readings, the cursor moves on, and it is never ahead of the bus
    # (one IMU period of slack: the reading and the subscriber are not the same instant).
    print("web viewer lag samples:", json.dumps(samples))
    assert len(samples) >= 10, (samples, out[-2000:])
    assert cursor_seen[-1] > cursor_seen[0] + 5.0, cursor_seen
    lags = [lag for _, lag in samples]
    assert min(lags) > -0.05, lags
    report = {"samples": len(lags), "median_lag_s": sorted(lags)[len(lags) // 2],
              "max_lag_s": max(lags), "session_s": session_s}
    print("web viewer lag:", json.dumps(report))
    if budget is not None:
        assert max(lags) <= float(budget), report
