"""Test support: record a synthetic session through the telemetry pipeline into an .rrd file."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import rerun as rr

from lab.telemetry.demo import publish_synthetic
from services.common.memory_bus import MemoryBus
from services.telemetry.config import TelemetryConfig
from services.telemetry.service import TelemetryPipeline

DURATION_S = 3.0
RATE_HZ = 100.0


def record_session(path: Path, vehicles: tuple[str, ...] = ("blimp1",),
                   duration_s: float = DURATION_S, rate_hz: float = RATE_HZ
                   ) -> TelemetryPipeline:
    """Publish a synthetic session on a MemoryBus, log it through the pipeline to `path`."""
    rec = rr.RecordingStream("blimp-test")
    rec.set_sinks(rr.FileSink(str(path)))
    hub: dict[str, list[Any]] = defaultdict(list)
    ground = MemoryBus("ground", hub)
    pipeline = TelemetryPipeline(rec, TelemetryConfig(vehicle_id="ground"))
    pipeline.subscribe(ground)
    pipeline.start()
    try:
        publish_synthetic(hub, duration_s, vehicles, imu_rate_hz=rate_hz, status_rate_hz=rate_hz)
        assert pipeline.drain(timeout_s=30.0), "the pipeline did not drain"
    finally:
        pipeline.stop()
        rec.flush()
        rec.disconnect()
    return pipeline
