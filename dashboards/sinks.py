"""Where the logger's rows go: the recording file at full rate, live viewers few messages a second.

A live viewer (web or native, through Rerun's gRPC) that cannot keep up makes Rerun's sender
block ("re_grpc_server broadcast: Sender has been blocked"), which stalled telemetry and its
shutdown. So live viewers get their own recording stream behind `QueuedSink`: a bounded queue
and a sender thread; when the viewer stalls, the queue fills and further sends are dropped and
counted, never blocking the logger, and the file keeps every row. The same recording id is used
for both streams, so a file and a live view are the same recording.

What binds a live viewer is the number of messages, not rows (measured with
`lab/measure/lag_probe.py`; README, "The dashboard"): Rerun's viewer ingests incoming
messages only inside a frame, for at most ~10 ms per frame, and headless Chromium with software
WebGL draws the dashboard at ~1-4 frames/s on a loaded 2-core machine, so a browser takes a few
dozen messages a second. Every `send_columns` call is one message (one chunk of one entity):
the full recording sends ~400 a second. So the live stream is built to a `LiveLayout`
(`dashboards.blueprint.live_layout`): only what the dashboard shows, the series of one plot
merged into one multi-instance entity, poses, trails and arrows sent only at their newest, all of
it gathered and sent after a flush, at most every `send_period_s`: ~30 messages a second per
vehicle.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

log = logging.getLogger(__name__)


class DirectSink:
    """Sends on the caller's thread (a file sink never stalls for long)."""

    thin_period_s: float | None = None

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.dropped = 0

    def log_static(self, entity: str, archetype: Any) -> None:
        self.rec.log(entity, archetype, static=True)

    def send(self, entity: str, indexes: list[Any], columns: list[Any]) -> None:
        self.rec.send_columns(entity, indexes=indexes, columns=columns)

    def send_blueprint(self, blueprint: Any) -> None:
        self.rec.send_blueprint(blueprint)

    def close(self) -> None:
        pass


# --- What a live viewer gets ---------------------------------------------------------------------

KEEP, LATEST, MERGE = "keep", "latest", "merge"
"""Routes of an entity on the live stream: as is; only its newest row per send period; as one
instance of a merged entity. An entity with no route is not sent live (the file has it)."""

Route = tuple[str, str, int]
"""(KEEP | LATEST | MERGE, entity to send to, instance index in the merged entity)."""


@dataclass(frozen=True)
class LiveLayout:
    """What the live stream carries, as a function of an entity path (`route`) and of which
    static entities are sent (`keep_static`); built by `dashboards.blueprint.live_layout`."""

    route: Callable[[str], Route | None]
    keep_static: Callable[[str], bool]
    group_members: Callable[[str], tuple[str, ...]]
    """The member entities of a merged entity, in instance order."""


def _concat_times(batches: list[list[rr.TimeColumn]]) -> list[rr.TimeColumn]:
    out = []
    for i, first in enumerate(batches[0]):
        times = np.concatenate([np.asarray(b[i].times) for b in batches])
        kind = times.dtype.kind
        if kind == "M":
            out.append(rr.TimeColumn(first.timeline, timestamp=times))
        elif kind == "m":
            out.append(rr.TimeColumn(first.timeline, duration=times))
        else:
            out.append(rr.TimeColumn(first.timeline, sequence=times))
    return out


class _Arrow:
    """A component batch made of an arrow array (what `rr.ComponentColumn` reads from one)."""

    def __init__(self, descriptor: Any, array: pa.Array) -> None:
        self._descriptor, self._array = descriptor, array

    def as_arrow_array(self) -> pa.Array:
        return self._array

    def component_descriptor(self) -> Any:
        return self._descriptor


def _concat_sends(sends: list[tuple[Any, Any]]) -> list[tuple[Any, Any]]:
    """Sends of one entity in one period as one send, when they have the same timelines and
    components (else as they are)."""
    if len(sends) < 2:
        return sends
    first_ix, first_cols = sends[0]
    shape = ([c.timeline for c in first_ix], [str(c.descriptor) for c in first_cols])
    if any(([c.timeline for c in ix], [str(c.descriptor) for c in cols]) != shape
           for ix, cols in sends[1:]):
        return sends
    indexes = _concat_times([ix for ix, _ in sends])
    columns = []
    for k, col in enumerate(first_cols):
        arrays, offsets, base = [], [np.zeros(1, dtype=np.int32)], 0
        for _, cols in sends:
            array = cols[k].component_batch.as_arrow_array()
            own = cols[k]._offsets
            own = np.arange(len(array) + 1, dtype=np.int32) if own is None else np.asarray(own)
            arrays.append(array)
            offsets.append(own[1:] + base)
            base += int(own[-1])
        columns.append(rr.ComponentColumn(col.descriptor, _Arrow(col.descriptor,
                                                                 pa.concat_arrays(arrays)),
                                          offsets=np.concatenate(offsets).astype(np.int32)))
    return [(indexes, columns)]


def _scalar_values(columns: list[Any]) -> np.ndarray | None:
    """The scalars of a one-component Scalars send, else None."""
    if len(columns) != 1 or columns[0].descriptor != rr.Scalars.descriptor_scalars():
        return None
    return np.asarray(columns[0].component_batch.as_arrow_array().to_numpy(zero_copy_only=False),
                      dtype=np.float64)


@dataclass
class _Group:
    """Rows of one merged entity gathered in one send period: per flush, its members' values."""

    members: tuple[str, ...]
    batches: list[tuple[list[rr.TimeColumn], dict[int, np.ndarray]]] = field(default_factory=list)
    by_indexes: dict[int, int] = field(default_factory=dict)

    def add(self, indexes: list[rr.TimeColumn], slot: int, values: np.ndarray) -> None:
        # The members of one flush come from one ScalarStream and share its `indexes` object.
        key = id(indexes)
        at = self.by_indexes.get(key)
        if at is None:
            at = self.by_indexes[key] = len(self.batches)
            self.batches.append((indexes, {}))
        self.batches[at][1][slot] = values

    def columns(self) -> tuple[list[rr.TimeColumn], list[rr.ComponentColumn]] | None:
        complete = [(ix, vals) for ix, vals in self.batches
                    if vals and len({len(v) for v in vals.values()}) == 1]
        if not complete:
            return None
        n = len(self.members)
        rows = []
        for _, vals in complete:
            length = len(next(iter(vals.values())))
            block = np.full((length, n), np.nan)
            for slot, v in vals.items():
                block[:, slot] = v
            rows.append(block)
        values = np.concatenate(rows)
        scalars = rr.ComponentColumn(rr.Scalars.descriptor_scalars(),
                                     rr.components.ScalarBatch(values.reshape(-1)),
                                     lengths=[n] * len(values))
        return _concat_times([ix for ix, _ in complete]), [scalars]


def _series_style(archetype: Any) -> tuple[str | None, int | None, type] | None:
    """(name, colour, style class) of a one-series SeriesLines/SeriesPoints, else None."""
    if not isinstance(archetype, rr.SeriesLines | rr.SeriesPoints):
        return None
    names = archetype.names.as_arrow_array().to_pylist() if archetype.names is not None else []
    colors = archetype.colors.as_arrow_array().to_pylist() if archetype.colors is not None else []
    return (names[0] if names else None, colors[0] if colors else None, type(archetype))


_SETTLE_S = 0.02
"""After the first row of a flush arrives, the rest of that flush comes within this much."""


class QueuedSink:
    """The live viewers' sink: a bounded queue, a sender thread, and a `LiveLayout`.

    The sender takes everything queued right after a flush of the logger, at most every
    `send_period_s`, and sends it shaped by the layout (see the module doc; the telemetry's is
    `dashboards.blueprint.live_layout()`); when the queue is full, sends are dropped and counted,
    never blocking the logger. `thin_period_s`: scalar streams give this sink at most one row per
    this much vehicle time. Static data and blueprints are never dropped (they wait for room, up
    to a second).
    """

    def __init__(self, rec: rr.RecordingStream, *, layout: LiveLayout,
                 thin_period_s: float | None = 0.1, send_period_s: float = 0.4,
                 max_pending: int = 5000) -> None:
        # The layout is given, not looked up: the blueprint builds it from this module's types.
        self.rec = rec
        self.thin_period_s = thin_period_s
        self.send_period_s = send_period_s
        self.layout = layout
        self.dropped = 0
        self.messages_sent = 0
        self.send_errors = 0
        self.sent_by_entity: collections.Counter[str] = collections.Counter()
        """Messages sent per entity (the blueprint counts as "")."""
        self.not_live = 0
        """Sends the layout leaves to the file only."""
        self._styles: dict[str, tuple[str | None, int | None, type]] = {}
        self._styled: dict[str, tuple[Any, ...]] = {}
        self._queue: queue.Queue[tuple[str, Any, Any, Any] | None] = queue.Queue(max_pending)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-viewer-sender", daemon=True)
        self._thread.start()

    def log_static(self, entity: str, archetype: Any) -> None:
        self._put(("static", entity, archetype, None), wait_s=1.0)

    def send(self, entity: str, indexes: list[Any], columns: list[Any]) -> None:
        self._put(("columns", entity, indexes, columns))

    def send_blueprint(self, blueprint: Any) -> None:
        self._put(("blueprint", "", blueprint, None), wait_s=1.0)

    def _put(self, item: tuple[str, Any, Any, Any], wait_s: float = 0.0) -> None:
        try:
            if wait_s > 0:
                self._queue.put(item, timeout=wait_s)
            else:
                self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def _run(self) -> None:
        # Send right after a flush of the logger (its rows arrive together), and at most once
        # per send period: a row waits for the logger's flush, and at most one period more.
        last_send = -float("inf")
        while True:
            try:
                first = self._queue.get(timeout=0.2)
            except queue.Empty:
                if self._stopping.is_set():
                    return
                continue
            wait_s = max(_SETTLE_S, last_send + self.send_period_s - time.monotonic())
            if first is not None and not self._stopping.is_set():
                self._stopping.wait(wait_s)
            items: list[tuple[str, Any, Any, Any]] = []
            ended = first is None
            while not ended:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is None:
                    ended = True
                else:
                    items.append(item)
            if first is not None:
                items.insert(0, first)
            last_send = time.monotonic()
            try:
                self._send_period(items)
            except Exception:  # a viewer gone away (or a bad row) must not end the thread
                self.send_errors += 1
                if self.send_errors == 1:
                    log.exception("live viewer send failed (counted from now on)")
            if ended:
                return

    def _emit(self, fn: Callable[[], Any], entity: str = "") -> None:
        fn()
        self.messages_sent += 1
        self.sent_by_entity[entity] += 1

    def _send_period(self, items: list[tuple[str, Any, Any, Any]]) -> None:
        """Send what one period gathered: statics and blueprints first, in order, then data."""
        rec, layout = self.rec, self.layout
        groups: dict[str, _Group] = {}
        latest: dict[str, tuple[Any, Any]] = {}
        ordered: dict[str, list[tuple[Any, Any]]] = {}
        for kind, entity, a, b in items:
            if kind == "blueprint":
                self._emit(lambda a=a: rec.send_blueprint(a))
            elif kind == "static":
                style = _series_style(a)
                route = layout.route(entity)
                if style is not None and route is not None and route[0] == MERGE:
                    self._styles[entity] = style  # becomes a style of the merged entity
                elif layout.keep_static(entity) or (route is not None and route[0] != MERGE):
                    self._emit(lambda e=entity, a=a: rec.log(e, a, static=True), entity)
            else:
                route = layout.route(entity)
                if route is None:
                    self.not_live += 1
                    continue
                how, target, slot = route
                if how == MERGE:
                    values = _scalar_values(b)
                    if values is None:
                        self.not_live += 1
                        continue
                    group = groups.get(target)
                    if group is None:
                        group = groups[target] = _Group(layout.group_members(target))
                    group.add(a, slot, values)
                elif how == LATEST:
                    latest[target] = (a, b)
                else:
                    ordered.setdefault(target, []).append((a, b))
        for target, group in groups.items():
            self._style(target, group.members)
            cols = group.columns()
            if cols is not None:
                self._emit(lambda t=target, c=cols: rec.send_columns(t, indexes=c[0],
                                                                     columns=c[1]), target)
        for target, (a, b) in latest.items():
            self._emit(lambda t=target, a=a, b=b: rec.send_columns(t, indexes=a, columns=b),
                       target)
        for target, sends in ordered.items():
            for a, b in _concat_sends(sends):
                self._emit(lambda t=target, a=a, b=b: rec.send_columns(t, indexes=a, columns=b),
                           target)

    def _style(self, target: str, members: tuple[str, ...]) -> None:
        """Names and colours of a merged entity's series, from its members' own (sent again
        when a member's style arrives late)."""
        styles = tuple(self._styles.get(m) for m in members)
        if self._styled.get(target) == styles or not any(styles):
            return
        self._styled[target] = styles
        names = [s[0] if s and s[0] else m.rsplit("/", 1)[-1] for s, m in zip(styles, members,
                                                                          strict=True)]
        colors = [s[1] for s in styles if s and s[1] is not None]
        cls = next((s[2] for s in styles if s), rr.SeriesLines)
        packed = np.asarray(colors, dtype=np.uint32) if len(colors) == len(members) else None
        self._emit(lambda: self.rec.log(target, cls(names=names, colors=packed), static=True),
                   target)

    @property
    def pending(self) -> int:
        return self._queue.qsize()

    def close(self, timeout_s: float = 0.5) -> None:
        """Send what is queued and stop; what could not be sent by then is dropped (it is a
        live view)."""
        self._stopping.set()
        with contextlib.suppress(queue.Full):
            self._queue.put(None, timeout=timeout_s)
        self._thread.join(timeout_s)
