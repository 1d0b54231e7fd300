"""Typed publish/subscribe over a Zenoh session, and an in-memory bus with the same interface.

The only shared module that imports zenoh. Decoding is strict: a payload that does not validate
against the topic's model is counted and dropped, never raised into the service loop and never
handed to a callback (so it can never reach a motor).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar

from pydantic import BaseModel

from schemas.codec import DecodeError, decode, encode
from schemas.topics import Qos, Topic

M = TypeVar("M", bound=BaseModel)
Callback = Callable[[Any, str], None]
"""Called with (message, key) for every valid message, on the bus's delivery thread."""


@dataclass
class TopicCounters:
    received: int = 0
    rejected: int = 0
    published: int = 0
    last_reject_reason: str | None = None


@dataclass
class BusStats:
    """Per-topic counters, safe to read from any thread (values are plain ints)."""

    topics: dict[str, TopicCounters] = field(default_factory=lambda: defaultdict(TopicCounters))
    callback_errors: int = 0

    def as_counters(self) -> dict[str, int]:
        out: dict[str, int] = {"callback_errors": self.callback_errors}
        for name, c in sorted(self.topics.items()):
            out[f"{name}.received"] = c.received
            out[f"{name}.rejected"] = c.rejected
            out[f"{name}.published"] = c.published
        return out


class Latest(Generic[M]):
    """Latest-value holder: the controller reads the newest input, never a backlog."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: tuple[M, float] | None = None

    def set(self, message: M, arrival_monotonic_s: float) -> None:
        with self._lock:
            self._value = (message, arrival_monotonic_s)

    def get(self) -> tuple[M, float] | None:
        """(message, host monotonic arrival time) or None if nothing arrived yet."""
        with self._lock:
            return self._value


class Publisher(Protocol):
    def put(self, message: BaseModel) -> None: ...


class Bus(Protocol):
    """What services use; ZenohBus and MemoryBus implement it."""

    vehicle_id: str
    stats: BusStats

    def publisher(self, topic: Topic, **fill: str) -> Publisher: ...

    def subscribe(self, topic: Topic, callback: Callback, *, vehicle_id: str | None = None,
                  **fill: str) -> None: ...

    def latest(self, topic: Topic, **fill: str) -> Latest[Any]: ...

    def put_raw(self, key: str, payload: bytes) -> None: ...


class _BusBase:
    """Decoding, counting and callback protection shared by both buses."""

    def __init__(self, vehicle_id: str) -> None:
        self.vehicle_id = vehicle_id
        self.stats = BusStats()

    def _deliver(self, topic: Topic, payload: bytes, key: str, callback: Callback) -> None:
        counters = self.stats.topics[topic.name]
        message = decode(topic.model, payload)
        if isinstance(message, DecodeError):
            counters.rejected += 1
            counters.last_reject_reason = message.reason
            return
        counters.received += 1
        try:
            callback(message, key)
        except Exception:  # noqa: BLE001 - a faulty handler must not kill delivery; counted
            self.stats.callback_errors += 1

    def _key(self, topic: Topic, vehicle_id: str | None, fill: dict[str, str]) -> str:
        vid = vehicle_id or self.vehicle_id
        if "{service}" in topic.suffix and "service" not in fill:
            return topic.wildcard(vid)
        return topic.key(vid, **fill) if fill else topic.key(vid)

    def latest(self, topic: Topic, **fill: str) -> Latest[Any]:
        holder: Latest[Any] = Latest()
        self.subscribe(topic, lambda m, _k: holder.set(m, time.monotonic()), **fill)
        return holder


# --- Zenoh ------------------------------------------------------------------------------------

def _qos_kwargs(qos: Qos) -> dict[str, Any]:
    import zenoh

    if qos is Qos.COMMAND:
        return {"priority": zenoh.Priority.INTERACTIVE_HIGH,
                "congestion_control": zenoh.CongestionControl.BLOCK, "express": True}
    if qos is Qos.STREAM:
        return {"priority": zenoh.Priority.DATA_HIGH,
                "congestion_control": zenoh.CongestionControl.BLOCK, "express": True}
    return {"priority": zenoh.Priority.DATA, "congestion_control": zenoh.CongestionControl.DROP}


class _ZenohPublisher:
    def __init__(self, bus: ZenohBus, topic: Topic, key: str) -> None:
        self._counters = bus.stats.topics[topic.name]
        self._publisher = bus.session.declare_publisher(key, **_qos_kwargs(topic.qos))
        self._model = topic.model

    def put(self, message: BaseModel) -> None:
        if not isinstance(message, self._model):
            raise TypeError(f"expected {self._model.__name__}, got {type(message).__name__}")
        self._publisher.put(encode(message))
        self._counters.published += 1


class ZenohBus(_BusBase):
    """A Zenoh session with typed publishers and subscribers. Use as a context manager."""

    def __init__(self, config: Any, vehicle_id: str) -> None:
        super().__init__(vehicle_id)
        self._config = config
        self.session: Any = None
        self._declared: list[Any] = []

    def __enter__(self) -> ZenohBus:
        import zenoh

        self.session = zenoh.open(self._config)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.session is None:
            return
        for entity in reversed(self._declared):
            with contextlib.suppress(Exception):  # already gone with the session
                entity.undeclare()
        self._declared.clear()
        self.session.close()
        self.session = None

    def publisher(self, topic: Topic, **fill: str) -> Publisher:
        pub = _ZenohPublisher(self, topic, topic.key(self.vehicle_id, **fill))
        self._declared.append(pub._publisher)
        return pub

    def subscribe(self, topic: Topic, callback: Callback, *, vehicle_id: str | None = None,
                  **fill: str) -> None:
        key = self._key(topic, vehicle_id, fill)

        def on_sample(sample: Any) -> None:
            self._deliver(topic, sample.payload.to_bytes(), str(sample.key_expr), callback)

        self._declared.append(self.session.declare_subscriber(key, on_sample))

    def put_raw(self, key: str, payload: bytes) -> None:
        """Publish bytes with no validation: for tests that inject malformed payloads."""
        self.session.put(key, payload)

    def declare_token(self, key: str) -> None:
        self._declared.append(self.session.liveliness().declare_token(key))

    def declare_queryable(self, key: str, handler: Callable[[bytes | None], bytes]) -> None:
        """Reply to each query with handler(payload); the handler must not raise."""

        def on_query(query: Any) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else None
            try:
                reply = handler(payload)
            except Exception as exc:  # noqa: BLE001
                reply = f'{{"ok": false, "error": "internal error: {type(exc).__name__}"}}'.encode()
            query.reply(query.key_expr, reply)

        self._declared.append(self.session.declare_queryable(key, on_query))

    def query(self, key: str, payload: bytes, timeout_s: float = 2.0) -> list[bytes]:
        replies = self.session.get(key, payload=payload, timeout=timeout_s)
        out: list[bytes] = []
        for reply in replies:
            if reply.ok is not None:
                out.append(reply.ok.payload.to_bytes())
        return out


# --- In memory (unit tests) --------------------------------------------------------------------

class _MemoryPublisher:
    def __init__(self, bus: MemoryBus, topic: Topic, key: str) -> None:
        self._bus, self._topic, self._key = bus, topic, key

    def put(self, message: BaseModel) -> None:
        if not isinstance(message, self._topic.model):
            raise TypeError(f"expected {self._topic.model.__name__}, got {type(message).__name__}")
        self._bus.stats.topics[self._topic.name].published += 1
        self._bus.put_raw(self._key, encode(message))


class MemoryBus(_BusBase):
    """Synchronous in-process bus with the same interface, for unit tests of services.

    Several MemoryBus objects sharing one `hub` see each other's messages, like sessions on one
    network. Delivery is synchronous and in publish order.
    """

    def __init__(self, vehicle_id: str = "test", hub: dict[str, list[Any]] | None = None) -> None:
        super().__init__(vehicle_id)
        self.hub: dict[str, list[Any]] = hub if hub is not None else defaultdict(list)
        self.raw_log: list[tuple[str, bytes]] = []

    def __enter__(self) -> MemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for subs in self.hub.values():
            subs[:] = [s for s in subs if s[0] is not self]

    def publisher(self, topic: Topic, **fill: str) -> Publisher:
        return _MemoryPublisher(self, topic, topic.key(self.vehicle_id, **fill))

    def subscribe(self, topic: Topic, callback: Callback, *, vehicle_id: str | None = None,
                  **fill: str) -> None:
        pattern = self._key(topic, vehicle_id, fill)
        self.hub.setdefault(pattern, []).append((self, topic, callback))

    def put_raw(self, key: str, payload: bytes) -> None:
        self.raw_log.append((key, payload))
        for pattern, subs in list(self.hub.items()):
            if _matches(pattern, key):
                for bus, topic, callback in list(subs):
                    bus._deliver(topic, payload, key, callback)


def _matches(pattern: str, key: str) -> bool:
    """Key-expression match for the chunk wildcard '*' (all this project uses)."""
    p, k = pattern.split("/"), key.split("/")
    return len(p) == len(k) and all(a == "*" or a == b for a, b in zip(p, k, strict=True))
