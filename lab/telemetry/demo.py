"""A dashboard demo with no vehicle: synthetic messages logged through the telemetry pipeline.

`python -m lab.telemetry.demo --web --hold` serves a synthetic two-blimp session to the web
viewer (tests use it to check the viewer renders); `--save FILE` records it. Uses the in-memory
bus, so it needs no Zenoh peers.
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from dashboards.blueprint import dashboard_blueprint
from dashboards.entities import log_ring
from dashboards.recording import LiveRecording, ViewerOptions, open_recording
from lab.telemetry.synthetic import synthetic_events
from services.common.memory_bus import MemoryBus
from services.telemetry.config import TelemetryConfig
from services.telemetry.service import TelemetryPipeline


def publish_synthetic(pipeline_bus_hub: dict[str, list[Any]], duration_s: float,
                      vehicles: Sequence[str], *, imu_rate_hz: float = 100.0,
                      status_rate_hz: float = 100.0, realtime: bool = False,
                      stop: threading.Event | None = None) -> int:
    """Publish a synthetic session on MemoryBus sessions sharing `hub`; returns messages sent."""
    buses: dict[str, MemoryBus] = {}
    publishers: dict[tuple[str, str, str], Any] = {}
    started = time.monotonic()
    sent = 0
    for t, topic, key, message in synthetic_events(duration_s, tuple(vehicles), imu_rate_hz,
                                                   status_rate_hz):
        if stop is not None and stop.is_set():
            break
        vid = key.split("/", 2)[1]
        if realtime:
            ahead = t - (time.monotonic() - started)
            if ahead > 0:
                time.sleep(ahead)
        bus = buses.setdefault(vid, MemoryBus(vid, pipeline_bus_hub))
        service = getattr(message, "service", "")
        cell = (vid, topic.name, service)
        if cell not in publishers:
            fill = {"service": service} if service else {}
            publishers[cell] = bus.publisher(topic, **fill)
        publishers[cell].put(message)
        sent += 1
    return sent


def run_demo(options: ViewerOptions, *, duration_s: float = 10.0,
             vehicles: Sequence[str] = ("blimp1", "blimp2"), realtime: bool = False,
             hold: bool = False, announce: Callable[[str], None] = print,
             stop: threading.Event | None = None) -> LiveRecording:
    """Log a synthetic session to the sinks of `options`; with `hold`, keep serving until `stop`."""
    stop = stop or threading.Event()
    live = open_recording(options, recording_name="blimp dashboard demo",
                          blueprint=dashboard_blueprint(list(vehicles)), announce=announce)
    log_ring(live.rec, (2.0, 0.5, -1.2), 0.5, normal_ned=(0.0, 1.0, 0.0))
    hub: dict[str, list[Any]] = defaultdict(list)
    ground = MemoryBus("ground", hub)
    pipeline = TelemetryPipeline(live.rec, TelemetryConfig(vehicle_id="ground",
                                                           vehicles=tuple(vehicles)))
    pipeline.subscribe(ground)
    pipeline.start()
    try:
        publish_synthetic(hub, duration_s, vehicles, realtime=realtime, stop=stop)
        pipeline.drain()
    finally:
        pipeline.stop()
    live.rec.flush()
    announce("demo logged")
    if hold:
        while not stop.wait(0.2):
            pass
    return live


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--web", action="store_true")
    parser.add_argument("--web-port", type=int, default=9090)
    parser.add_argument("--grpc-port", type=int, default=9876)
    parser.add_argument("--save", type=Path)
    parser.add_argument("--spawn", action="store_true")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--vehicles", default="blimp1,blimp2", help="Comma-separated ids.")
    parser.add_argument("--realtime", action="store_true")
    parser.add_argument("--hold", action="store_true", help="Keep serving until SIGTERM/Ctrl-C.")
    args = parser.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    options = ViewerOptions(web=args.web, web_port=args.web_port, grpc_port=args.grpc_port,
                            save_path=args.save, spawn=True if args.spawn else None)
    vehicles = tuple(v for v in args.vehicles.split(",") if v)
    live = run_demo(options, duration_s=args.duration, vehicles=vehicles, realtime=args.realtime,
                    hold=args.hold, announce=lambda line: print(line, flush=True), stop=stop)
    live.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
