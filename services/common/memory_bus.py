"""The in-memory bus: the `Bus` protocol without a network, for unit tests of service shells.

Synchronous, in publish order; the same key check, size limit and strict decoding as on Zenoh
(`services.common.bus._BusBase`). Several MemoryBus objects sharing one `hub` dict see each
other's messages, queryables and liveliness tokens, like sessions on one network.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from pydantic import BaseModel

from schemas.codec import encode
from schemas.topics import Topic
from services.common.bus import (
    Callback,
    Followed,
    LivelinessCallback,
    Publisher,
    QueryHandler,
    _BusBase,
    _checked_query,
)

_QUERYABLES = "\x00queryables"
_TOKENS = "\x00tokens"
_LIVELINESS = "\x00liveliness"


class _MemoryPublisher:
    def __init__(self, bus: MemoryBus, topic: Topic, key: str) -> None:
        self._bus, self._topic, self._key = bus, topic, key

    def put(self, message: BaseModel) -> None:
        if not isinstance(message, self._topic.model):
            raise TypeError(f"expected {self._topic.model.__name__}, got {type(message).__name__}")
        with self._bus.stats.lock:
            self._bus.stats.topics[self._topic.name].published += 1
        self._bus.put_raw(self._key, encode(message))


class MemoryBus(_BusBase):
    """Synchronous in-process bus with the same interface, for unit tests of services.

    Several MemoryBus objects sharing one `hub` (a dict) see each other's messages, queryables
    and liveliness tokens, like sessions on one network. Delivery is synchronous and in publish
    order; the same key check, size limit and strict decoding as on Zenoh apply.
    """

    def __init__(self, vehicle_id: str = "test", hub: dict[str, Any] | None = None) -> None:
        super().__init__(vehicle_id)
        self.hub: dict[str, Any] = hub if hub is not None else defaultdict(list)
        self.raw_log: list[tuple[str, bytes]] = []
        self._tokens: list[str] = []

    def __enter__(self) -> MemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _list(self, name: str) -> list[Any]:
        return self.hub.setdefault(name, [])

    def close(self) -> None:
        for name, subs in list(self.hub.items()):
            if name in (_TOKENS,):
                continue
            subs[:] = [s for s in subs if s[0] is not self]
        tokens = self._list(_TOKENS)
        for key in self._tokens:
            tokens.remove(key)
            self._notify_liveliness(key, alive=False)
        self._tokens.clear()

    def publisher(self, topic: Topic, **fill: str) -> Publisher:
        return _MemoryPublisher(self, topic, topic.key(self.vehicle_id, **fill))

    def subscribe(self, topic: Topic, callback: Callback, *, vehicle_id: str | None = None,
                  depth: int | None = None, follow: Followed | None = None,
                  **fill: str) -> None:
        # Delivery is synchronous here: no mailbox, so no lanes (`follow` is the ZenohBus's).
        pattern = self._key(topic, vehicle_id, fill)
        self._list(pattern).append((self, topic, callback))

    def put_raw(self, key: str, payload: bytes) -> None:
        self.raw_log.append((key, payload))
        for pattern, subs in list(self.hub.items()):
            if pattern.startswith("\x00") or not _intersects(pattern, key):
                continue
            for bus, topic, callback in list(subs):
                if len(payload) > topic.max_payload_bytes:
                    bus._oversized(topic, len(payload))
                else:
                    bus._accept(topic, pattern, payload, key, callback)

    def declare_queryable(self, key: str, handler: QueryHandler,
                          max_payload_bytes: int = 8192) -> None:
        self._list(_QUERYABLES).append((self, key, handler, max_payload_bytes))

    def query(self, key: str, payload: bytes, timeout_s: float = 2.0) -> list[bytes]:
        return [_checked_query(handler, payload, limit)
                for _bus, qkey, handler, limit in list(self._list(_QUERYABLES))
                if _intersects(qkey, key)]

    def declare_token(self, key: str) -> None:
        self._list(_TOKENS).append(key)
        self._tokens.append(key)
        self._notify_liveliness(key, alive=True)

    def subscribe_liveliness(self, key_expr: str, callback: LivelinessCallback) -> None:
        self._list(_LIVELINESS).append((self, key_expr, callback))
        for key in list(self._list(_TOKENS)):  # history, as zenoh's history=True
            if _intersects(key_expr, key):
                callback(key, True)

    def _notify_liveliness(self, key: str, *, alive: bool) -> None:
        for _bus, pattern, callback in list(self._list(_LIVELINESS)):
            if _intersects(pattern, key):
                callback(key, alive)


def _intersects(pattern: str, key: str) -> bool:
    """Zenoh's intersection for the chunk wildcard '*' (all this project uses), both sides."""
    p, k = pattern.split("/"), key.split("/")
    return len(p) == len(k) and all(
        a == "*" or b == "*" or a == b for a, b in zip(p, k, strict=True))
