"""Web viewer mode: served on a port, and real headless Chromium renders the dashboard."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lab.measure.viewer_state import CHROMIUM, CHROMIUM_ARGS, CRASHED_JS, STARTED_JS
from tests.dashboards.test_screenshot import picture_stats
from tests.helpers.procs import REPO, env, free_port

pytestmark = pytest.mark.skipif(not os.path.exists(CHROMIUM),
                                reason=f"chromium is not installed at {CHROMIUM} "
                                "(apt-get install chromium)")


def _start_demo(web_port: int, grpc_port: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "lab.telemetry.demo", "--web", "--web-port", str(web_port),
         "--grpc-port", str(grpc_port), "--duration", "2", "--vehicles", "blimp1", "--hold"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO, env=env(),
        start_new_session=True, stdin=subprocess.DEVNULL)


def _stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    if proc.stdout:
        proc.stdout.close()


def _wait_for_url(proc: subprocess.Popen[str], deadline: float) -> str:
    assert proc.stdout is not None
    url = None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"the demo exited early (code {proc.poll()})")
        found = re.search(r"web viewer: (\S+)", line)
        if found:
            url = found.group(1)
        if "demo logged" in line and url:
            return url
    raise AssertionError("no web viewer URL in time")


@pytest.mark.timeout(240)
def test_web_viewer_renders_the_dashboard_in_headless_chromium(tmp_path: Path):
    from playwright.sync_api import sync_playwright

    web_port, grpc_port = free_port(), free_port()
    proc = _start_demo(web_port, grpc_port)
    shot = Path(os.environ.get("WEB_SHOT", tmp_path / "web.png"))
    try:
        url = _wait_for_url(proc, time.monotonic() + 60)
        assert url.startswith(f"http://127.0.0.1:{web_port}/?url=")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                        args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 720})
                page.goto(url, wait_until="domcontentloaded", timeout=30_000)
                page.wait_for_function(STARTED_JS, timeout=45_000)
                assert not page.evaluate(CRASHED_JS)
                assert page.evaluate("() => document.getElementById('center_text')"
                                     ".classList.contains('hidden')")
                # Software WebGL on a busy machine paints slowly: poll until the data is drawn.
                deadline = time.monotonic() + 120
                stats: dict[str, float] = {}
                while time.monotonic() < deadline:
                    page.screenshot(path=str(shot))
                    stats = picture_stats(shot)
                    if stats["coloured"] > 0.01:
                        break
                    time.sleep(2)
            finally:
                browser.close()
        # The loading screen is one flat colour (std ~1, nothing unlike the background).
        assert stats["std"] > 10 and stats["non_background"] > 0.02, stats
        assert stats["coloured"] > 0.01, f"the viewer showed no data: {stats}"
    finally:
        _stop(proc)
