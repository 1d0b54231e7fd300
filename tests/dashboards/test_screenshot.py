"""A headless screenshot of a recorded session shows the dashboard, not a blank window."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from lab.screenshot import RendererUnavailable, renderer_problem, screenshot
from tests.telemetry.recorded import record_session

PROBLEM = renderer_problem()


def picture_stats(path) -> dict[str, float]:
    """Spread of brightness, share of pixels unlike the background, share of coloured pixels."""
    rgb = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    grey = rgb.mean(axis=2)
    values, counts = np.unique(rgb.reshape(-1, 3).astype(np.uint8), axis=0, return_counts=True)
    background = values[np.argmax(counts)].astype(np.float64)
    unlike = np.abs(rgb - background).sum(axis=2) > 30
    saturation = rgb.max(axis=2) - rgb.min(axis=2)
    return {"std": float(grey.std()), "non_background": float(unlike.mean()),
            "coloured": float((saturation > 80).mean())}


@pytest.mark.timeout(120)
@pytest.mark.skipif(PROBLEM is not None, reason=f"no headless renderer: {PROBLEM}")
def test_screenshot_of_a_recording_is_the_dashboard(tmp_path):
    rrd = tmp_path / "session.rrd"
    record_session(rrd, ("blimp1", "blimp2"))
    out = screenshot(rrd, tmp_path / "shot.png", size=(1280, 720), timeout_s=90)
    with Image.open(out) as image:
        assert image.size == (1280, 720)
    stats = picture_stats(out)
    assert stats["std"] > 10, stats
    assert stats["non_background"] > 0.05, stats
    assert stats["coloured"] > 0.005, stats  # plot lines, phase lanes, blimps


def test_a_missing_recording_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such recording"):
        screenshot(tmp_path / "missing.rrd", tmp_path / "x.png")


def test_no_vulkan_driver_is_reported_as_renderer_unavailable(tmp_path, monkeypatch):
    import lab.screenshot as module

    monkeypatch.setattr(module, "vulkan_drivers", lambda: [])
    rrd = tmp_path / "empty.rrd"
    rrd.write_bytes(b"")
    with pytest.raises(RendererUnavailable, match="mesa-vulkan-drivers"):
        screenshot(rrd, tmp_path / "x.png")
