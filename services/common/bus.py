"""Typed publish/subscribe, queries and liveliness over a Zenoh session, and an in-memory bus with
the same interface (the `Bus` protocol, implemented completely by both).

The only shared module that imports zenoh. Every received payload goes through one path
(`_BusBase._accept`): a concrete key of the subscribed pattern, the topic's size limit, then the
strict codec. A payload that fails is counted by kind and dropped, never raised into a service
and never handed to a callback (so it can never reach a motor). On Zenoh the checks and the
callback run on one consumer thread per subscription, fed by a bounded mailbox
(`services.common.mailbox`), so zenoh's delivery threads only copy bytes. The in-memory bus
delivers synchronously, in publish order, which is what unit tests want.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar

from pydantic import BaseModel

from schemas.codec import DecodeError, RejectKind, decode, encode
from schemas.topics import Qos, Topic, key_matches
from services.common.mailbox import Dispatcher

log = logging.getLogger("bus")
M = TypeVar("M", bound=BaseModel)
Callback = Callable[[Any, str], None]
"""Called with (message, key) for every valid message, on the subscription's consumer thread."""
Followed = Callable[[], str | None]
"""The session id the subscriber follows now (None: none yet); its payloads get their own
mailbox lane, which no other peer's payloads can overwrite."""
QueryHandler = Callable[[bytes | None], bytes]
"""Answers one query's payload (None: no payload) with the reply's bytes."""
LivelinessCallback = Callable[[str, bool], None]
"""Called with (token key, alive) when a token appears (True) or disappears (False)."""

CONTROL_DEPTH = 8
"""Mailbox depth for subscriptions that act on the newest value (the controller's inputs, the
driver's motor commands): a flood delays the newest input by at most this many decodes."""

CALLBACK_ERROR_LOG_PERIOD_S = 10.0
"""A failing callback is logged once, then at most once per this period with the count between."""


@dataclass
class TopicCounters:
    received: int = 0
    rejected: int = 0
    published: int = 0
    overwritten: int = 0
    """Payloads dropped unread because the subscription's mailbox was full (newest kept)."""
    followed_overwritten: int = 0
    """The same, in the followed session's own lane (only that session's payloads fill it)."""
    rejected_by_kind: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    last_reject_reason: str | None = None


@dataclass
class BusStats:
    """Per-topic counters; updated under one lock, plain ints to read from any thread."""

    topics: dict[str, TopicCounters] = field(default_factory=lambda: defaultdict(TopicCounters))
    callback_errors: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def reject(self, topic: str, error: DecodeError) -> None:
        with self.lock:
            c = self.topics[topic]
            c.rejected += 1
            c.rejected_by_kind[error.kind] += 1
            c.last_reject_reason = error.reason

    def as_counters(self) -> dict[str, int]:
        with self.lock:
            out: dict[str, int] = {"callback_errors": self.callback_errors}
            for name, c in sorted(self.topics.items()):
                out[f"{name}.received"] = c.received
                out[f"{name}.rejected"] = c.rejected
                out[f"{name}.published"] = c.published
                if c.overwritten:
                    out[f"{name}.overwritten"] = c.overwritten
                if c.followed_overwritten:
                    out[f"{name}.followed_overwritten"] = c.followed_overwritten
                for kind, n in sorted(c.rejected_by_kind.items()):
                    out[f"{name}.rejected.{kind}"] = n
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
    """What services use; ZenohBus (here) and MemoryBus (services.common.memory_bus) implement
    all of it."""

    vehicle_id: str
    stats: BusStats

    def publisher(self, topic: Topic, **fill: str) -> Publisher: ...

    def subscribe(self, topic: Topic, callback: Callback, *, vehicle_id: str | None = None,
                  depth: int | None = None, follow: Followed | None = None,
                  **fill: str) -> None: ...

    def latest(self, topic: Topic, **fill: str) -> Latest[Any]: ...

    def put_raw(self, key: str, payload: bytes) -> None: ...

    def declare_queryable(self, key: str, handler: QueryHandler,
                          max_payload_bytes: int = 8192) -> None: ...

    def query(self, key: str, payload: bytes, timeout_s: float = 2.0) -> list[bytes]: ...

    def declare_token(self, key: str) -> None: ...

    def subscribe_liveliness(self, key_expr: str, callback: LivelinessCallback) -> None: ...

    def close(self) -> None: ...


class _BusBase:
    """Key check, size limit, strict decoding, counting and callback protection for both buses."""

    def __init__(self, vehicle_id: str) -> None:
        self.vehicle_id = vehicle_id
        self.stats = BusStats()
        self._error_log: dict[str, tuple[float, int]] = {}

    def _accept(self, topic: Topic, pattern: str, payload: bytes, key: str,
                callback: Callback) -> None:
        if not key_matches(pattern, key):
            self.stats.reject(topic.name, DecodeError(
                f"{topic.model.__name__}: key {key[:80]!r} is not a concrete key of {pattern}",
                RejectKind.KEY))
            return
        message = decode(topic.model, payload, topic.max_payload_bytes)
        if isinstance(message, DecodeError):
            self.stats.reject(topic.name, message)
            return
        with self.stats.lock:
            self.stats.topics[topic.name].received += 1
        try:
            callback(message, key)
        except Exception:  # a faulty handler must not kill delivery: counted, logged per burst
            with self.stats.lock:
                self.stats.callback_errors += 1
            self._log_callback_error(topic.name)

    def _log_callback_error(self, topic_name: str) -> None:
        now = time.monotonic()
        last_s, suppressed = self._error_log.get(topic_name, (-1e9, 0))
        if now - last_s >= CALLBACK_ERROR_LOG_PERIOD_S:
            more = f" ({suppressed} more since the last report)" if suppressed else ""
            log.exception("callback for %s failed%s", topic_name, more)
            self._error_log[topic_name] = (now, 0)
        else:
            self._error_log[topic_name] = (last_s, suppressed + 1)

    def _key(self, topic: Topic, vehicle_id: str | None, fill: dict[str, str]) -> str:
        vid = vehicle_id or self.vehicle_id
        if "{service}" in topic.suffix and "service" not in fill:
            return topic.wildcard(vid)
        return topic.key(vid, **fill) if fill else topic.key(vid)

    def _oversized(self, topic: Topic, size: int) -> None:
        self.stats.reject(topic.name, DecodeError(
            f"{topic.model.__name__}: {size} bytes > {topic.max_payload_bytes}",
            RejectKind.OVERSIZED))

    def latest(self, topic: Topic, **fill: str) -> Latest[Any]:
        holder: Latest[Any] = Latest()
        self.subscribe(topic, lambda m, _k: holder.set(m, time.monotonic()), **fill)  # type: ignore[attr-defined]
        return holder


def _session_lane(follow: Followed | None) -> Callable[[bytes], bool]:
    """Whether a raw payload belongs in the followed session's mailbox lane.

    Sorted before parsing, on zenoh's thread, so it must be cheap: the followed session id (16
    hex digits) occurring in the payload. A payload that only pretends (a copied session id, which
    unsigned operation cannot tell from the real one) lands in that lane and is then judged by
    the codec and the service like any other; junk with no session id, or any other session's,
    never does."""
    if follow is None:
        return lambda _data: False
    cache: dict[str, bytes] = {}

    def lane(data: bytes) -> bool:
        session = follow()
        if session is None:
            return False
        needle = cache.get(session)
        if needle is None:
            cache.clear()  # one entry: the session followed now
            needle = cache[session] = f'"{session}"'.encode()
        return needle in data

    return lane


def _checked_query(handler: QueryHandler, payload: bytes | None, max_bytes: int) -> bytes:
    if payload is not None and len(payload) > max_bytes:
        return f'{{"ok": false, "error": "request of {len(payload)} bytes > {max_bytes}"}}'.encode()
    try:
        return handler(payload)
    except Exception as exc:  # noqa: BLE001 - a query must always get an answer
        log.exception("query handler failed")
        return f'{{"ok": false, "error": "internal error: {type(exc).__name__}"}}'.encode()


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
        self._stats = bus.stats
        self._name = topic.name
        self._publisher = bus.session.declare_publisher(key, **_qos_kwargs(topic.qos))
        self._model = topic.model

    def put(self, message: BaseModel) -> None:
        if not isinstance(message, self._model):
            raise TypeError(f"expected {self._model.__name__}, got {type(message).__name__}")
        self._publisher.put(encode(message))
        with self._stats.lock:
            self._stats.topics[self._name].published += 1


class ZenohBus(_BusBase):
    """A Zenoh session with typed publishers and subscribers. Use as a context manager."""

    def __init__(self, config: Any, vehicle_id: str) -> None:
        super().__init__(vehicle_id)
        self._config = config
        self.session: Any = None
        self._declared: list[Any] = []
        self._dispatchers: list[Dispatcher] = []

    def __enter__(self) -> ZenohBus:
        import zenoh

        self.session = zenoh.open(self._config)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.session is None:
            return
        for dispatcher in self._dispatchers:  # no callback runs once close returns
            dispatcher.close()
        self._dispatchers.clear()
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
                  depth: int | None = None, follow: Followed | None = None,
                  **fill: str) -> None:
        pattern = self._key(topic, vehicle_id, fill)
        limit = topic.max_payload_bytes

        def handle(item: tuple[bytes, str]) -> None:
            self._accept(topic, pattern, item[0], item[1], callback)

        def overwritten() -> None:  # called under the mailbox's lock; stats' lock is separate
            with self.stats.lock:
                self.stats.topics[topic.name].overwritten += 1

        def followed_overwritten() -> None:
            with self.stats.lock:
                self.stats.topics[topic.name].followed_overwritten += 1

        dispatcher = Dispatcher(f"rx-{topic.name}", depth or topic.mailbox_depth, handle,
                                overwritten, followed_overwritten)
        self._dispatchers.append(dispatcher)
        offer = dispatcher.mailbox.offer
        lane = _session_lane(follow)

        def on_sample(sample: Any) -> None:
            # zenoh's thread: measure, copy, sort by session, hand off. Nothing is parsed here.
            payload = sample.payload
            size = len(payload)
            if size > limit:
                self._oversized(topic, size)
                return
            data = payload.to_bytes()
            offer((data, str(sample.key_expr)), lane(data))

        self._declared.append(self.session.declare_subscriber(pattern, on_sample))

    def put_raw(self, key: str, payload: bytes) -> None:
        """Publish bytes with no validation: for tests that inject malformed payloads."""
        self.session.put(key, payload)

    def declare_token(self, key: str) -> None:
        self._declared.append(self.session.liveliness().declare_token(key))

    def subscribe_liveliness(self, key_expr: str, callback: LivelinessCallback) -> None:
        import zenoh

        def on_sample(sample: Any) -> None:
            try:
                callback(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
            except Exception:  # noqa: BLE001
                with self.stats.lock:
                    self.stats.callback_errors += 1
                self._log_callback_error("liveliness")

        self._declared.append(
            self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True))

    def declare_queryable(self, key: str, handler: QueryHandler,
                          max_payload_bytes: int = 8192) -> None:
        """Reply to each query with handler(payload), on a worker thread (not zenoh's)."""

        def handle(query: Any) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else None
            with contextlib.suppress(Exception):  # the querier may be gone
                query.reply(query.key_expr, _checked_query(handler, payload, max_payload_bytes))
            with contextlib.suppress(Exception):
                query.drop()

        dispatcher = Dispatcher("rx-query", 4, handle)
        self._dispatchers.append(dispatcher)
        self._declared.append(self.session.declare_queryable(key, dispatcher.mailbox.offer))

    def query(self, key: str, payload: bytes, timeout_s: float = 2.0) -> list[bytes]:
        replies = self.session.get(key, payload=payload, timeout=timeout_s)
        out: list[bytes] = []
        for reply in replies:
            if reply.ok is not None:
                out.append(reply.ok.payload.to_bytes())
        return out
