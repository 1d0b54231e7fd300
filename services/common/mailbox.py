"""Bounded hand-off of raw payloads from a transport's delivery thread to one consumer thread.

Why: zenoh calls subscriber callbacks on its own threads. Parsing there lets a flood of payloads
(malformed, oversized, or just many) hold those threads and grow a backlog in front of the
control loop. Here the delivery thread only appends the payload (O(1), never blocks on parsing);
when the box is full the oldest payload is dropped and counted, so memory is bounded by depth x
the topic's payload limit and the consumer always works on the newest inputs. The consumer is
woken at once through a condition variable (no polling), so the hand-off adds only a thread
wake-up to the latency.

Two lanes per box: the followed session's payloads (the one source session the consumer acts
on: the bound pilot, the live driver, the bound controller) and everything else. Each keeps its
own newest `depth`, so junk or a flood from any other peer, however fast, can only overwrite its
own lane, never the followed session's commands; the followed lane is drained first. Memory stays
bounded (2 x depth payloads) whatever the number of source sessions: there is no per-session
table to grow.

Pure threading: no zenoh, no clock reads.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable
from typing import Any


class Mailbox:
    """Two bounded FIFOs (the followed session's, the others') that keep the newest `depth` items
    each; `offer` never blocks."""

    def __init__(self, depth: int, on_overwrite: Callable[[], None] | None = None,
                 on_followed_overwrite: Callable[[], None] | None = None) -> None:
        if depth < 1:
            raise ValueError("mailbox depth must be at least 1")
        self.depth = depth
        self._on_overwrite = on_overwrite
        self._on_followed_overwrite = on_followed_overwrite
        self._items: collections.deque[Any] = collections.deque()
        self._followed: collections.deque[Any] = collections.deque()
        self._cond = threading.Condition(threading.Lock())
        self._closed = False
        self.offered = 0
        self.overwritten = 0
        self.followed_overwritten = 0

    def offer(self, item: Any, followed: bool = False) -> bool:
        """Append `item` to its lane; drops (and counts) that lane's oldest if full. False once
        closed."""
        with self._cond:
            if self._closed:
                return False
            self.offered += 1
            lane = self._followed if followed else self._items
            if len(lane) >= self.depth:
                lane.popleft()
                if followed:
                    self.followed_overwritten += 1
                    if self._on_followed_overwrite is not None:
                        self._on_followed_overwrite()
                else:
                    self.overwritten += 1
                    if self._on_overwrite is not None:
                        self._on_overwrite()
            lane.append(item)
            self._cond.notify()
        return True

    def take_all(self) -> list[Any] | None:
        """Block until items are waiting; return them all, the followed lane's first (each lane
        oldest first), or None when closed."""
        with self._cond:
            while not self._items and not self._followed and not self._closed:
                self._cond.wait()
            if not self._items and not self._followed:
                return None
            items = [*self._followed, *self._items]
            self._followed.clear()
            self._items.clear()
            return items

    def close(self) -> None:
        """Wake the consumer; items still waiting are discarded."""
        with self._cond:
            self._closed = True
            self._items.clear()
            self._followed.clear()
            self._cond.notify_all()


class Dispatcher:
    """One consumer thread draining one mailbox into `handle(item)`.

    `handle` must not raise (the bus wraps callbacks); if it does, the thread survives.
    """

    def __init__(self, name: str, depth: int, handle: Callable[[Any], None],
                 on_overwrite: Callable[[], None] | None = None,
                 on_followed_overwrite: Callable[[], None] | None = None) -> None:
        self.mailbox = Mailbox(depth, on_overwrite, on_followed_overwrite)
        self._handle = handle
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            items = self.mailbox.take_all()
            if items is None:
                return
            for item in items:
                try:
                    self._handle(item)
                except Exception:  # noqa: BLE001, S112 - the bus counts and logs; keep draining
                    continue

    def close(self, timeout_s: float = 2.0) -> None:
        self.mailbox.close()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
