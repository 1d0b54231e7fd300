"""pymavlink as the ground station, for the bridge's tests: a reader thread keeps every message."""

from __future__ import annotations

import os
import threading
import time
from collections import defaultdict
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink


class Gcs:
    def __init__(self, url: str, system_id: int = 255) -> None:
        self.conn = mavutil.mavlink_connection(url, dialect="ardupilotmega",
                                               source_system=system_id, source_component=190)
        self.lock = threading.Lock()
        self.messages: dict[str, list[tuple[float, Any]]] = defaultdict(list)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        while not self.stop.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is not None:
                with self.lock:
                    self.messages[msg.get_type()].append((time.monotonic(), msg))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2)
        self.conn.close()

    def get(self, kind: str, since: float = 0.0) -> list[Any]:
        with self.lock:
            return [m for t, m in self.messages[kind] if t >= since]

    def timed(self, kind: str, since: float = 0.0) -> list[tuple[float, Any]]:
        with self.lock:
            return [(t, m) for t, m in self.messages[kind] if t >= since]

    def wait_for(self, kind: str, predicate: Any = None, timeout_s: float = 5.0,
                 since: float = 0.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for m in self.get(kind, since):
                if predicate is None or predicate(m):
                    return m
            time.sleep(0.02)
        raise AssertionError(f"no {kind} matching within {timeout_s} s; "
                             f"last: {self.get(kind)[-3:]}")

    # --- what a ground station sends -------------------------------------------------------
    def command(self, target: int, command: int, *params: float) -> float:
        p = list(params) + [0.0] * (7 - len(params))
        sent = time.monotonic()
        self.conn.mav.command_long_send(target, 1, command, 0, *p)
        return sent

    def ack(self, command: int, since: float, timeout_s: float = 5.0) -> Any:
        return self.wait_for("COMMAND_ACK", lambda m: m.command == command, timeout_s, since)

    def manual(self, target: int, x: int, y: int, z: int, r: int) -> None:
        self.conn.mav.manual_control_send(target, x, y, z, r, 0)

    def param_set(self, target: int, name: str, value: float) -> float:
        sent = time.monotonic()
        self.conn.mav.param_set_send(target, 1, name.encode(), value,
                                     mavlink.MAV_PARAM_TYPE_REAL32)
        return sent
