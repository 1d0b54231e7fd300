"""The batching half of the logger: buffered streams, flushes, and the sinks they go to.

`BatchingLogger` holds the per-stream buffers of `dashboards.columns` and sends them to every
sink of `dashboards.sinks` on flush: the file gets every row, a live viewer the rows thinned to
`LoggerOptions.live_period_s`. `dashboards.entities.EntityLogger` builds on it with the
message-to-entity map.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import rerun as rr

from dashboards.blueprint import live_layout
from dashboards.colours import rgba
from dashboards.columns import EventStream, ScalarStream, Times, columns_of, thin, time_columns
from dashboards.paths import body_path
from dashboards.sinks import DirectSink, QueuedSink
from services.common.vehicle import VehicleParams


@dataclass(frozen=True)
class LoggerOptions:
    """Tuning of EntityLogger; defaults keep up with 200 Hz IMU + 200 Hz status per vehicle."""

    flush_interval_s: float = 0.2
    """Buffered rows are sent at least this often (wall clock); the live view lags by this much."""
    max_rows: int = 400
    """...or when one stream has this many rows."""
    trail_points: int = 600
    trail_period_s: float = 0.2
    """Vehicle time between trail updates (the trail is a whole LineStrips3D per update)."""
    arrows_period_s: float = 0.05
    """Vehicle time between thrust-arrow updates."""
    arrow_length_m: float = 0.15
    """Arrow length of a full-scale motor command."""
    live_period_s: float = 0.04
    """Live viewers get at most one row per series per this much vehicle time (25 Hz)."""
    max_counters: int = 64
    """Heartbeat counters plotted per service at most (a peer cannot grow the entity tree)."""
    vehicle_params: VehicleParams = field(default_factory=VehicleParams)


class BatchingLogger:
    """Buffers rows per stream and sends them as columns to its sinks (see the module doc)."""

    def __init__(self, rec: rr.RecordingStream | None, options: LoggerOptions | None = None,
                 *, wall_clock: Any = time.time, live_rec: rr.RecordingStream | None = None
                 ) -> None:
        self.rec = rec
        self.options = options or LoggerOptions()
        self._wall = wall_clock
        self.sinks: list[DirectSink | QueuedSink] = []
        if rec is not None:
            self.sinks.append(DirectSink(rec))
        if live_rec is not None:
            self.sinks.append(QueuedSink(live_rec, layout=live_layout(),
                                         thin_period_s=self.options.live_period_s))
        self._scalars: dict[tuple[tuple[str, ...], tuple[str, ...]], ScalarStream] = {}
        self._states: dict[tuple[str, tuple[str, ...]], EventStream] = {}
        self._texts: dict[tuple[str, tuple[str, ...]], EventStream] = {}
        self._poses: dict[tuple[str, tuple[str, ...]], EventStream] = {}
        self._pose_thin: dict[tuple[str, tuple[str, ...]], float] = {}
        self._paths: dict[tuple[str, str, str], tuple[str, ...]] = {}
        self._named: set[str] = set()
        self._last_flush = self._wall()
        self.rows_logged = 0

    @property
    def live_dropped(self) -> int:
        """Sends a live viewer could not take (dropped, never blocking)."""
        return sum(s.dropped for s in self.sinks if isinstance(s, QueuedSink))

    def send_blueprint(self, blueprint: Any) -> None:
        for sink in self.sinks:
            sink.send_blueprint(blueprint)

    def maybe_flush(self, now_s: float | None = None) -> bool:
        now = self._wall() if now_s is None else now_s
        full = any(len(s.rows) >= self.options.max_rows for s in self._scalars.values())
        if full or now - self._last_flush >= self.options.flush_interval_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Send every buffered row (thinned to the live sinks)."""
        self._last_flush = self._wall()
        thin_period = next((s.thin_period_s for s in self.sinks if s.thin_period_s), None)
        for stream in self._scalars.values():
            n = len(stream.rows)
            full, thinned = stream.take(thin_period)
            self.rows_logged += n * len(stream.entities)
            for sink in self.sinks:
                for entity, indexes, columns in (thinned if sink.thin_period_s else full):
                    sink.send(entity, indexes, columns)
        for (entity, _), stream in self._states.items():
            taken = stream.take()
            if taken:
                indexes, values = taken
                self._send(entity, indexes, [rr.ComponentColumn(
                    rr.StateChange.descriptor_state(), rr.components.TextBatch(values))])
        for (entity, _), stream in self._texts.items():
            taken = stream.take()
            if taken:
                indexes, values = taken
                self._send(entity, indexes, [
                    rr.ComponentColumn(rr.TextLog.descriptor_text(),
                                       rr.components.TextBatch([v[0] for v in values])),
                    rr.ComponentColumn(rr.TextLog.descriptor_level(),
                                       rr.components.TextLogLevelBatch([v[1] for v in values])),
                ])
        for key, stream in self._poses.items():
            self._flush_poses(key, stream, thin_period)

    def _flush_poses(self, key: tuple[str, tuple[str, ...]], stream: EventStream,
                     thin_period: float | None) -> None:
        if not stream.values:
            return
        timelines, times, values = stream.timelines, [list(c) for c in stream.times], \
            list(stream.values)
        stream.take()  # clears

        def columns(rows: list[Any]) -> list[rr.ComponentColumn]:
            out = [rr.ComponentColumn(rr.Transform3D.descriptor_quaternion(),
                                      rr.components.RotationQuatBatch([v[1] for v in rows]))]
            if rows[0][0] is not None:  # a stream holds poses either all with or without
                out.append(rr.ComponentColumn(
                    rr.Transform3D.descriptor_translation(),
                    rr.components.Translation3DBatch([v[0] for v in rows])))
            return out

        for sink in self.sinks:
            if sink.thin_period_s and thin_period:
                keep, self._pose_thin[key] = thin(times[0], thin_period,
                                                  self._pose_thin.get(key, -float("inf")))
                if keep:
                    sink.send(key[0], time_columns(timelines, [[c[i] for i in keep]
                                                              for c in times]),
                              columns([values[i] for i in keep]))
            else:
                sink.send(key[0], time_columns(timelines, times), columns(values))

    def close(self) -> None:
        """Flush and stop the live sender (what it could not send is dropped)."""
        self.flush()
        for sink in self.sinks:
            sink.close()
    def _log_static(self, entity: str, archetype: Any) -> None:
        for sink in self.sinks:
            sink.log_static(entity, archetype)

    def _send(self, entity: str, indexes: list[Any], columns: list[Any]) -> None:
        for sink in self.sinks:
            sink.send(entity, indexes, columns)

    def _scalar(self, vid: str, group: str, names: tuple[str, ...], times: Times,
                values: Sequence[float], make_paths: Any, labels: Sequence[str] | None = None,
                colors: Sequence[int] | None = None, points: bool = False) -> None:
        cache_key = (vid, group, "|".join(names))
        paths = self._paths.get(cache_key)
        if paths is None:
            paths = make_paths()
            self._paths[cache_key] = paths
            for i, path in enumerate(paths):
                if path not in self._named:
                    self._named.add(path)
                    style = rr.SeriesPoints if points else rr.SeriesLines
                    self._log_static(path, style(
                        names=[labels[i] if labels else path.rsplit("/", 1)[-1]],
                        colors=rgba([colors[i % len(colors)]]) if colors else None))
        timelines = tuple(name for name, _ in times)
        key = (paths, timelines)
        stream = self._scalars.get(key)
        if stream is None:
            stream = ScalarStream(paths, timelines)
            self._scalars[key] = stream
        stream.append(times, tuple(values))

    def _state(self, vehicle: Any, entity: str, times: Times, value: str,
               colors: dict[str, int]) -> tuple[bool, str | None]:
        """Record a state if it changed: (changed, previous state or None the first time)."""
        old = vehicle.states.get(entity)
        if old == value:
            return False, old
        if old is None:
            values = list(colors)
            self._log_static(entity, rr.StateConfiguration(
                values=values, colors=rgba([colors[v] for v in values])))
        vehicle.states[entity] = value
        self._event(self._states, entity, times, value)
        return True, old

    def _text(self, entity: str, times: Times, text: str, level: str) -> None:
        self._event(self._texts, entity, times, (text, level))

    def _pose(self, vid: str, times: Times, translation: Sequence[float] | None,
              quat_xyzw: Sequence[float]) -> None:
        # Attitude-only poses (IMU) and full poses (truth) go to separate streams.
        entity = body_path(vid)
        kind = "pose" if translation is not None else "attitude"
        self._event(self._poses, entity, times,
                    (tuple(translation) if translation is not None else None, tuple(quat_xyzw)),
                    stream_key=(entity, (*(n for n, _ in times), kind)))

    @staticmethod
    def _event(store: dict[tuple[str, tuple[str, ...]], EventStream], entity: str, times: Times,
               value: Any, stream_key: tuple[str, tuple[str, ...]] | None = None) -> None:
        timelines = tuple(name for name, _ in times)
        key = stream_key or (entity, timelines)
        stream = store.get(key)
        if stream is None:
            stream = EventStream(timelines)
            store[key] = stream
        stream.append(times, value)

    def _send_now(self, entity: str, times: Times, archetype: Any) -> None:
        """One row, now, with explicit times (low-rate entities: trail, arrows, summaries)."""
        indexes = time_columns(tuple(n for n, _ in times), [[t] for _, t in times])
        self._send(entity, indexes, columns_of(archetype))

