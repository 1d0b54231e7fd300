"""The telemetry service: subscribes to every topic of the chosen vehicles and streams to Rerun.

Bus callbacks never block on Rerun: they put (arrival time, vehicle, topic, message) into a
bounded queue and return; when the queue is full the message is dropped and counted. One worker
thread takes from the queue and logs through `dashboards.entities.EntityLogger`, which batches
the high-rate series. Every `health_period_s` the worker also logs telemetry's own view of each
vehicle (receive rates, drops, rejections, a summary table). The service reports DEGRADED in its
heartbeat while it is dropping.

Bounded whatever the peers send: a key's vehicle chunk must be a valid vehicle id (a wildcard
`*` or an upper-case id is rejected and counted, never a phantom vehicle), at most
`max_vehicles` vehicles are tracked (later ones are counted as `foreign_vehicles`), and on stop
the worker logs what is queued for at most `stop_drain_s`, then drops the rest, so SIGTERM ends
the service in well under 2 s under any load.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import re
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import rerun as rr

from dashboards.blueprint import dashboard_blueprint
from dashboards.entities import LOGGED_TOPICS, EntityLogger, LoggerOptions, log_ring
from dashboards.recording import ViewerOptions, open_recording
from dashboards.rrd_writer import RrdFileWriter, WriterHealth
from dashboards.sinks import QueuedSink
from schemas.health import ServiceState
from schemas.topics import ROOT, Topic
from services.common.bus import Bus, BusStats
from services.common.runtime import ServiceRuntime
from services.common.vehicle import VehicleParams, load_vehicle_params
from services.telemetry.config import TelemetryConfig

log = logging.getLogger("telemetry")

_Item = tuple[float, str, Topic, Any]


def _vehicle_id_pattern() -> re.Pattern[str]:
    """The schemas' own VehicleId pattern (one definition of what a vehicle id is)."""
    from typing import get_args

    from schemas.common import VehicleId

    for meta in get_args(VehicleId)[1:]:
        for item in getattr(meta, "metadata", ()):
            pattern = getattr(item, "pattern", None)
            if pattern:
                return re.compile(pattern)
    raise RuntimeError("schemas.common.VehicleId has no pattern")


_VEHICLE_ID = _vehicle_id_pattern()


def vehicle_of(key: str) -> str | None:
    """The vehicle id chunk of a key `blimp/<vehicle_id>/...`; None for a foreign key or a
    chunk that is not a valid vehicle id (a wildcard put, say)."""
    parts = key.split("/", 2)
    if len(parts) < 2 or parts[0] != ROOT:
        return None
    return parts[1] if _VEHICLE_ID.fullmatch(parts[1]) else None


def viewer_options(config: TelemetryConfig) -> ViewerOptions:
    return ViewerOptions(spawn=config.spawn, web=config.web, web_port=config.web_port,
                         grpc_port=config.grpc_port, connect_url=config.connect_url,
                         save_path=config.save_path, save_dir=config.save_dir,
                         server_memory_limit=config.server_memory_limit)


class TelemetryPipeline:
    """Bus -> bounded queue -> worker thread -> Rerun. Start, feed (or subscribe), stop."""

    def __init__(self, rec: rr.RecordingStream | None, config: TelemetryConfig, *,
                 bus_stats: BusStats | None = None, vehicle_params: VehicleParams | None = None,
                 wall_clock: Callable[[], float] = time.time,
                 live_rec: rr.RecordingStream | None = None) -> None:
        self.rec = rec
        self.config = config
        self._wall = wall_clock
        self._queue: queue.Queue[_Item | None] = queue.Queue(maxsize=config.queue_size)
        self.logger = EntityLogger(rec, LoggerOptions(
            flush_interval_s=config.flush_interval_s, live_period_s=config.live_period_s,
            vehicle_params=vehicle_params or VehicleParams()), wall_clock=wall_clock,
            live_rec=live_rec)
        self._bus_stats = bus_stats
        self._lock = threading.Lock()
        self.received: dict[tuple[str, str], int] = defaultdict(int)
        self.dropped: dict[tuple[str, str], int] = defaultdict(int)
        self.logged: dict[tuple[str, str], int] = defaultdict(int)
        self.log_errors = 0
        self.last_error: str | None = None
        self.max_queue_depth = 0
        self._dropping_since_health = False
        self.dropping = False
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._stop_deadline = float("inf")
        self._known: list[str] = [v for v in config.vehicles if v != "*"]
        self._accepted: set[str] = set(self._known)
        self.rejected_keys = 0
        self.foreign_vehicles = 0
        self.dropped_on_stop = 0
        self._blueprint_vehicles: list[str] = []
        self._last_health = 0.0
        self._last_received: dict[tuple[str, str], int] = {}
        self.recording_health: Callable[[], WriterHealth] | None = None
        """The recording file's writer (set by `run` when saving): its errors are counted in
        the heartbeat and shown at the top of the health summary at once."""
        self._reported_write_errors = 0

    # -- bus side (any thread; must not block) ----------------------------------------------------

    def subscribe(self, bus: Bus) -> None:
        """Subscribe to every logged topic of every configured vehicle selector."""
        if self._bus_stats is None:
            self._bus_stats = bus.stats
        for selector in self.config.vehicles:
            for topic in LOGGED_TOPICS:
                bus.subscribe(topic, self._callback(topic), vehicle_id=selector)

    def _callback(self, topic: Topic) -> Callable[[Any, str], None]:
        def on_message(message: Any, key: str) -> None:
            self.offer(topic, message, key)

        return on_message

    def offer(self, topic: Topic, message: Any, key: str, arrival_s: float | None = None) -> bool:
        """Queue one message; False (and counted) if the queue is full."""
        if self._stop.is_set():
            return False  # stopping: a flood must not compete with the shutdown
        vid = self._accept(key)
        if vid is None:
            return False
        cell = (vid, topic.name)
        arrival = self._wall() if arrival_s is None else arrival_s
        try:
            self._queue.put_nowait((arrival, vid, topic, message))
        except queue.Full:
            with self._lock:
                self.dropped[cell] += 1
                self.received[cell] += 1
            self._dropping_since_health = True
            return False
        with self._lock:
            self.received[cell] += 1
        return True

    def _accept(self, key: str) -> str | None:
        """The vehicle of `key` if it is valid and tracked (bounded by `max_vehicles`)."""
        vid = key.split("/", 2)[1] if key.count("/") >= 1 else None
        if vid is not None and vid in self._accepted:  # the fast path: a known vehicle
            return vid
        vid = vehicle_of(key)
        if vid is None:
            with self._lock:
                self.rejected_keys += 1
            return None
        with self._lock:
            if vid in self._accepted:
                return vid
            if len(self._accepted) >= self.config.max_vehicles:
                self.foreign_vehicles += 1
                return None
            self._accepted.add(vid)
        return vid

    # -- worker -----------------------------------------------------------------------------------

    def start(self) -> None:
        self._thread = threading.Thread(target=self._work, name="telemetry-logger", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float | None = None) -> None:
        """Log what is queued (for at most `stop_drain_s`; the rest is dropped and counted),
        flush, and end the worker."""
        if self._thread is None:
            return
        self._stop_deadline = time.monotonic() + self.config.stop_drain_s
        self._stop.set()
        with contextlib.suppress(queue.Full):
            self._queue.put_nowait(None)
        self._thread.join(self.config.stop_drain_s + 1.0 if timeout_s is None else timeout_s)
        self._thread = None

    def drain(self, timeout_s: float = 10.0) -> bool:
        """Wait until everything queued so far is logged and flushed (for tests and benches)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._queue.unfinished_tasks == 0:
                return True
            time.sleep(0.005)
        return False

    def _work(self) -> None:
        get_timeout = min(self.config.flush_interval_s, 0.1)
        self._last_health = self._wall()
        while True:
            try:
                item = self._queue.get(timeout=get_timeout)
            except queue.Empty:
                item = None
                if self._stop.is_set():
                    break
            else:
                if item is None:
                    self._queue.task_done()
                    if self._stop.is_set() and self._queue.empty():
                        break
                    continue
                if self._stop.is_set() and time.monotonic() > self._stop_deadline:
                    self._queue.task_done()
                    self.dropped_on_stop += 1 + self._discard_queue()
                    break
                try:
                    self._log(item)
                finally:
                    self._queue.task_done()
                depth = self._queue.qsize()
                if depth > self.max_queue_depth:
                    self.max_queue_depth = depth
            self._housekeeping()
        self._housekeeping(force_health=True)
        self._safe(self.logger.close)

    def _discard_queue(self) -> int:
        n = 0
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return n
            self._queue.task_done()
            n += item is not None  # the stop sentinel is no message

    def _log(self, item: _Item) -> None:
        arrival, vid, topic, message = item
        if vid not in self._known:
            self._known.append(vid)
        try:
            self.logger.log(vid, topic, message, arrival)
        except Exception as exc:  # noqa: BLE001 - one bad message must not stop the recording
            self.log_errors += 1
            self.last_error = f"{topic.name}: {type(exc).__name__}: {exc}"
            return
        with self._lock:
            self.logged[(vid, topic.name)] += 1

    def _housekeeping(self, force_health: bool = False) -> None:
        if self._known != self._blueprint_vehicles:
            self._blueprint_vehicles = list(self._known)
            blueprint = dashboard_blueprint(self._blueprint_vehicles)
            self._safe(lambda: self.logger.send_blueprint(blueprint))
        now = self._wall()
        self._safe(lambda: self.logger.maybe_flush(now))
        writer = self.recording_health() if self.recording_health is not None else None
        if writer is not None and writer.write_errors != self._reported_write_errors:
            self._reported_write_errors = writer.write_errors
            force_health = True  # a failing recording is shown at once, not at the next period
        if force_health or now - self._last_health >= self.config.health_period_s:
            period = max(now - self._last_health, 1e-6)
            self._last_health = now
            self._safe(lambda: self._log_health(now, period))
            self.dropping = self._dropping_since_health
            self._dropping_since_health = False

    def _log_health(self, now: float, period_s: float) -> None:
        with self._lock:
            received = dict(self.received)
            dropped = dict(self.dropped)
        rejected = {}
        if self._bus_stats is not None:
            rejected = {name: c.rejected for name, c in list(self._bus_stats.topics.items())}
        for vid in self._known:
            rates: dict[str, float] = {}
            counts: dict[str, dict[str, int]] = {}
            for topic in LOGGED_TOPICS:
                cell = (vid, topic.name)
                n = received.get(cell, 0)
                rates[topic.name] = (n - self._last_received.get(cell, 0)) / period_s
                counts[topic.name] = {"received": n, "dropped": dropped.get(cell, 0),
                                      "rejected": rejected.get(topic.name, 0)}
            self.logger.log_health(vid, rates, counts, now, self.config.stale_after_s,
                                   recording_line(self.recording_health))
        self._last_received = received

    def _safe(self, fn: Callable[[], object]) -> None:
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - a viewer gone away must not kill the worker
            self.log_errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"

    # -- reporting --------------------------------------------------------------------------------

    def counters(self) -> dict[str, int]:
        """For the heartbeat: per topic (all vehicles) dropped and logged; queue depth.

        The bus adds `<topic>.received` and `<topic>.rejected` beside these.
        """
        with self._lock:
            cells = {"dropped": dict(self.dropped), "logged": dict(self.logged)}
        out: dict[str, int] = {"queue_depth": self._queue.qsize(),
                               "max_queue_depth": self.max_queue_depth,
                               "log_errors": self.log_errors,
                               "vehicles": len(self._known),
                               "rejected_keys": self.rejected_keys,
                               "foreign_vehicles": self.foreign_vehicles,
                               "dropped_on_stop": self.dropped_on_stop,
                               "live_dropped": self.logger.live_dropped}
        if self.recording_health is not None:
            writer = self.recording_health()
            out.update({"recording.written_bytes": writer.written_bytes,
                        "recording.write_errors": writer.write_errors,
                        "recording.lost_bytes": writer.lost_bytes})
        for kind, table in cells.items():
            for (_, name), n in table.items():
                key = f"{name}.{kind}"
                out[key] = out.get(key, 0) + n
        return out

    @property
    def vehicles(self) -> list[str]:
        return list(self._known)


def recording_line(health: Callable[[], WriterHealth] | None) -> str | None:
    """The health summary's first line about the recording file, or None when not saving."""
    if health is None:
        return None
    h = health()
    if h.write_errors:
        return (f"**RECORDING FAILING**: {h.write_errors} failed writes, {h.lost_bytes} bytes "
                f"lost ({h.last_error}); the flight goes on")
    return f"recording: {h.written_bytes / 1e6:.1f} MB written, no write error"


def recording_failing(writer: RrdFileWriter | None, reported: list[int]) -> bool:
    """True once per new batch of write errors (logged once per batch, not per error)."""
    if writer is None:
        return False
    h = writer.health()
    if h.write_errors == reported[0]:
        return False
    if reported[0] == 0:
        log.error("the recording cannot be written: %s (the flight goes on; counted as "
                  "recording.write_errors)", h.last_error)
    reported[0] = h.write_errors
    return True


def run(config: TelemetryConfig, bus: Bus, runtime: ServiceRuntime,
        announce: Callable[[str], None] = print) -> int:
    """Record the configured vehicles until `runtime.stop` (or `duration_s`); returns 0, or 1
    when the recording lost data."""
    params = load_vehicle_params(config.vehicle_file) if config.vehicle_file else VehicleParams()
    concrete = [v for v in config.vehicles if v != "*"]
    live = open_recording(viewer_options(config), recording_id=config.recording_id,
                          recording_name=f"blimp telemetry ({', '.join(config.vehicles)})",
                          blueprint=dashboard_blueprint(concrete), announce=announce)
    pipeline = TelemetryPipeline(live.file_rec, config, bus_stats=bus.stats,
                                 vehicle_params=params, live_rec=live.view_rec)
    if live.writer is not None:
        pipeline.recording_health = live.writer.health
    for rec in live.streams:
        for ring in config.rings:
            log_ring(rec, ring.center_ned_m, ring.radius_m, normal_ned=ring.normal_ned,
                     name=ring.name)
    runtime.counter_sources.append(pipeline.counters)
    pipeline.start()
    pipeline.subscribe(bus)
    runtime.start()
    runtime.set_state(ServiceState.RUNNING)
    started = time.monotonic()
    failures = [0]
    try:
        while not runtime.stop.wait(0.1):
            if config.duration_s is not None and time.monotonic() - started >= config.duration_s:
                break
            failing = recording_failing(live.writer, failures)
            wanted = (ServiceState.DEGRADED if pipeline.dropping or failing
                      else ServiceState.RUNNING)
            if runtime.state is not wanted or failing:
                if wanted is ServiceState.DEGRADED and not failing:
                    log.warning("dropping messages: the logger cannot keep up (%s)",
                                pipeline.counters())
                runtime.set_state(wanted)  # a heartbeat now: the failure is seen at once
    finally:
        t0 = time.monotonic()
        runtime.shutdown()  # the STOPPING heartbeat still reaches our own recording
        t1 = time.monotonic()
        pipeline.stop()
        t2 = time.monotonic()
        viewer_let_go = live.close(timeout_s=0.5)
        live_sinks = [s for s in pipeline.logger.sinks if isinstance(s, QueuedSink)]
        log.info("stopped: heartbeat %.2f s, logger %.2f s, sinks %.2f s (dropped on stop: %d, "
                 "live viewer dropped: %d, live viewer messages: %d in %.0f s)", t1 - t0,
                 t2 - t1, time.monotonic() - t2, pipeline.dropped_on_stop,
                 pipeline.logger.live_dropped, sum(s.messages_sent for s in live_sinks),
                 t0 - started)
        for sink in live_sinks:
            log.info("live viewer messages by entity: %s", sink.sent_by_entity.most_common(12))
        if live.save_path is not None and live.writer is not None:
            health = live.writer.health()
            if health.write_errors:
                announce(f"recording {live.save_path} INCOMPLETE: {health.write_errors} failed "
                         f"writes, {health.lost_bytes} bytes lost ({health.last_error})")
            else:
                announce(f"recorded {live.save_path}; view it with: blimp replay "
                         f"{live.save_path}")
        if not viewer_let_go:
            # Rerun's sender is stuck on a stalled viewer and would hold the interpreter's exit
            # (and its atexit flush) for ever; the file is complete, so leave now.
            log.warning("a live viewer did not take its last data; exiting without it")
            logging.shutdown()
            os._exit(0)
    # An incomplete recording is a failed run for scripts, though the flight went on.
    return 1 if live.writer is not None and live.writer.health().write_errors else 0
