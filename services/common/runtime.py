"""What every service shares: heartbeats, presence, stop signals and a deadline loop."""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

from schemas.common import Header
from schemas.health import Heartbeat, ServiceState
from schemas.topics import HEARTBEAT, PRESENCE, Topic
from services.common.bus import Bus
from services.common.sdnotify import sd_notify

log = logging.getLogger("runtime")
HEARTBEAT_PERIOD_S = 1.0
LAST_WORDS_GRACE_S = 0.15
"""Zenoh has no flush: after a service's final neutral command, wait this long before the
session closes so the command is on the wire rather than dropped with the session."""


class SequenceCounter:
    """Per-topic sequence numbers, starting at 0."""

    def __init__(self) -> None:
        self._next = 0

    def __call__(self) -> int:
        value = self._next
        self._next += 1
        return value


def _nothing() -> None:
    return None


class ServiceRuntime:
    """Heartbeat publishing, a liveliness token and stop handling for one service process.

    `stop` is set by SIGTERM/SIGINT (when handlers are installed) or by the service itself.
    Extra counters come from `counter_sources`, called at each heartbeat.
    """

    def __init__(
        self,
        bus: Bus,
        service: str,
        *,
        clock: Callable[[], float] = time.monotonic,
        heartbeat_period_s: float = HEARTBEAT_PERIOD_S,
    ) -> None:
        self.bus = bus
        self.service = service
        self.clock = clock
        self.stop = threading.Event()
        self.state = ServiceState.STARTING
        self.counters: dict[str, int] = {}
        self.counter_sources: list[Callable[[], dict[str, int]]] = [bus.stats.as_counters]
        self._period_s = heartbeat_period_s
        self._start_s = clock()
        self._seq = SequenceCounter()
        self._publisher = bus.publisher(HEARTBEAT, service=service)
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self.stamp_source: Callable[[], float] | None = (
            None  # vehicle clock, when the service has one
        )
        self.start_warnings: list[str] = []
        """Logged when the service starts (unsigned commands, an insecure radio link)."""
        self.started_hooks: list[Callable[[], None]] = []
        """Run at the end of `start` (start-up done): services.common.realtime's freeze and lock."""
        self.safe_point: Callable[[], None] = _nothing
        """Called by a loop right after its command is out: where a GC pause may land."""

    def install_signal_handlers(self) -> None:
        """SIGTERM and SIGINT set `stop`, so the service's loop ends and its `finally` runs."""

        def handler(signum: int, _frame: object) -> None:
            self.stop.set()

        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)

    def start(self) -> None:
        for warning in self.start_warnings:
            logging.getLogger(self.service).warning("%s", warning)
        self.bus.declare_token(PRESENCE.key(self.bus.vehicle_id, service=self.service))
        self.publish_heartbeat()
        sd_notify("READY=1")  # systemd Type=notify units: up once the first heartbeat is out
        self._thread = threading.Thread(target=self._heartbeat_loop, name="heartbeat", daemon=True)
        self._thread.start()
        for hook in self.started_hooks:
            hook()

    def set_state(self, state: ServiceState) -> None:
        self.state = state
        self.publish_heartbeat()

    def publish_heartbeat(self) -> None:
        counters = dict(self.counters)
        for source in self.counter_sources:
            counters.update(source())
        now = self.clock()
        stamp = self.stamp_source() if self.stamp_source else now - self._start_s
        with self._lock:
            self._publisher.put(
                Heartbeat(
                    header=Header(source=self.service, seq=self._seq(), stamp_s=max(stamp, 0.0)),
                    service=self.service,
                    state=self.state,
                    uptime_s=max(now - self._start_s, 0.0),
                    counters=counters,
                )
            )

    def _heartbeat_loop(self) -> None:
        while not self.stop.wait(self._period_s):
            try:
                self.publish_heartbeat()
                sd_notify("WATCHDOG=1")  # systemd's watchdog: fed only while beats go out
            except Exception as exc:  # noqa: BLE001 - one failed beat must not silence the rest
                self.counters["heartbeat_errors"] = self.counters.get("heartbeat_errors", 0) + 1
                log.warning("heartbeat not published: %s", exc)

    def shutdown(self, grace_s: float = LAST_WORDS_GRACE_S) -> None:
        self.stop.set()
        sd_notify("STOPPING=1")
        time.sleep(grace_s)
        with contextlib.suppress(Exception):  # the session may be gone already
            self.set_state(ServiceState.STOPPING)
        if self._thread is not None:
            self._thread.join(timeout=2.0)


class WaitTimeout(RuntimeError):
    """What a service waited for did not happen in time; the message is one line."""


def wait_until_seen(
    bus: Bus,
    topic: Topic,
    done: Callable[[set[str]], bool],
    label: Callable[[Any], str],
    timeout_s: float,
    stop: threading.Event,
    what: str,
) -> bool:
    """Subscribe to `topic` and block until `done(labels seen so far)`.

    Returns False if `stop` was set first; raises WaitTimeout after `timeout_s`.
    """
    seen: set[str] = set()
    ready = threading.Event()

    def on_message(message: Any, _key: str) -> None:
        seen.add(label(message))
        if done(seen):
            ready.set()

    bus.subscribe(topic, on_message)
    deadline = time.monotonic() + timeout_s
    while not ready.wait(0.05):
        if stop.is_set():
            return False
        if time.monotonic() > deadline:
            raise WaitTimeout(f"{what} not seen within {timeout_s:.0f}s")
    return True


class DeadlineLoop:
    """Fixed-rate loop on absolute deadlines: it never drifts, and counts overruns.

    A late iteration is not made up for by a burst: the next deadline skips ahead.
    """

    def __init__(
        self,
        period_s: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period_s = period_s
        self._clock = clock
        self._sleep = sleep
        self._next = clock() + period_s
        self.overruns = 0
        self.iterations = 0

    def wait(self, stop: threading.Event | None = None) -> bool:
        """Wait for the next deadline; False if `stop` was set meanwhile."""
        now = self._clock()
        delay = self._next - now
        if delay > 0:
            if stop is not None:
                if stop.wait(delay):
                    return False
            else:
                self._sleep(delay)
            self._next += self.period_s
        else:
            self.overruns += 1
            missed = int(-delay // self.period_s) + 1
            self._next += missed * self.period_s
        self.iterations += 1
        return stop is None or not stop.is_set()
