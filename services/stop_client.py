"""Sending a stop from the ground: `blimp stop` as a class and a function.

A StopCommand goes on its own topic (schemas.topics.STOP) and the controller honours it
whoever holds the vehicle. A put made before the session has met the controller's subscriber
reaches nobody, so `stop` repeats it (a stop is idempotent) until a controller status shows the
vehicle disarmed, or the timeout passes.
"""

from __future__ import annotations

import threading
import time
from typing import Any

STOP_SOURCE = "stop"
"""`header.source` of this tool's stops (one of STOP.allowed_sources)."""


class StopNotConfirmed(RuntimeError):
    """No controller status showed the vehicle disarmed in time; the message is one line."""


class StopStation:
    """One ground session that can stop a vehicle, any number of times."""

    def __init__(self, vehicle_id: str, settings: Any) -> None:
        from schemas.topics import CONTROLLER_STATUS, STOP
        from services.cli.common import service_signing
        from services.common.bus import ZenohBus
        from services.common.zenoh_config import build_config

        self.vehicle_id = vehicle_id
        signing = service_signing(STOP_SOURCE)  # a signed deployment refuses unsigned stops
        self._bus = ZenohBus(build_config(settings), vehicle_id).__enter__()
        self._bus.signing = signing
        self._pub = self._bus.publisher(STOP)
        self._seq = 0
        self._cond = threading.Condition()
        self._status: Any = None
        self._bus.subscribe(CONTROLLER_STATUS, self._on_status)

    def _on_status(self, status: Any, _key: str) -> None:
        with self._cond:
            self._status = status
            self._cond.notify_all()

    def latest_status(self) -> Any:
        with self._cond:
            return self._status

    def wait_status(self, predicate: Any, timeout_s: float) -> Any:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._status is None or not predicate(self._status):
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return self._status

    def put(self, action: str, reason: str) -> float:
        """Publish one StopCommand; returns the host monotonic time just before the put."""
        from schemas.common import Header
        from schemas.stop import StopAction, StopCommand

        command = StopCommand(header=Header(source=STOP_SOURCE, seq=self._seq,
                                            stamp_s=time.monotonic()),
                              action=StopAction(action), reason=reason)
        self._seq += 1
        sent = time.monotonic()
        self._pub.put(command)
        return sent

    def stop(self, action: str = "disarm", reason: str = "blimp stop",
             timeout_s: float = 3.0, repeat_s: float = 0.05) -> Any:
        """Stop until a status shows the vehicle disarmed; that status (or StopNotConfirmed)."""
        deadline = time.monotonic() + timeout_s
        while True:
            self.put(action, reason)
            status = self.wait_status(lambda s: not s.armed and s.stop is not None,
                                      min(repeat_s, max(deadline - time.monotonic(), 0.0)))
            if status is not None:
                return status
            if time.monotonic() >= deadline:
                raise StopNotConfirmed(
                    f"no controller status for vehicle {self.vehicle_id!r} showed it disarmed "
                    f"within {timeout_s:g} s (is it running? pass --connect)")

    def close(self) -> None:
        self._bus.close()

    def __enter__(self) -> StopStation:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
