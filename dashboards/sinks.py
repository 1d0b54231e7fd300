"""Where the logger's rows go: the recording file at full rate, live viewers thinned and queued.

A live viewer (web or native, through Rerun's gRPC) that cannot keep up makes Rerun's sender
block ("re_grpc_server broadcast: Sender has been blocked"), which stalled telemetry and its
shutdown. So live viewers get their own recording stream behind `QueuedSink`: a bounded queue
and a sender thread; when the viewer stalls, the queue fills and further sends are dropped and
counted, never blocking the logger, and the file keeps every row. The same recording id is used
for both streams, so a file and a live view are the same recording.
"""

from __future__ import annotations

import contextlib
import queue
import threading
from typing import Any

import rerun as rr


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


class QueuedSink:
    """Sends on its own thread from a bounded queue; drops (and counts) when the queue is full.

    `thin_period_s`: scalar streams send at most one row per this much vehicle time here.
    Static data and blueprints are never dropped (they wait for room, up to a second).
    """

    def __init__(self, rec: rr.RecordingStream, *, thin_period_s: float | None = 0.04,
                 max_pending: int = 2000) -> None:
        self.rec = rec
        self.thin_period_s = thin_period_s
        self.dropped = 0
        self._queue: queue.Queue[tuple[str, Any, Any, Any] | None] = queue.Queue(max_pending)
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
        while True:
            item = self._queue.get()
            if item is None:
                return
            kind, entity, a, b = item
            with contextlib.suppress(Exception):  # a viewer gone away must not end the thread
                if kind == "static":
                    self.rec.log(entity, a, static=True)
                elif kind == "columns":
                    self.rec.send_columns(entity, indexes=a, columns=b)
                else:
                    self.rec.send_blueprint(a)

    @property
    def pending(self) -> int:
        return self._queue.qsize()

    def close(self, timeout_s: float = 0.5) -> None:
        """Stop the sender; what it could not send by then is dropped (it is a live view)."""
        with contextlib.suppress(queue.Full):
            self._queue.put(None, timeout=timeout_s)
        self._thread.join(timeout_s)
