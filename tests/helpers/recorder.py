"""A Zenoh subscriber that records every message of one vehicle, for integration tests."""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from schemas.health import ServiceState
from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    SIM_TRUTH,
)
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config


class Recorder:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.messages: dict[str, list[Any]] = defaultdict(list)
        self.keys: dict[str, set[str]] = defaultdict(set)

    def on(self, name: str):  # noqa: ANN201
        def callback(message: Any, key: str) -> None:
            with self.lock:
                self.messages[name].append(message)
                self.keys[name].add(key)
        return callback

    def get(self, name: str) -> list[Any]:
        with self.lock:
            return list(self.messages[name])

    def wait_last_words(self, timeout_s: float = 10.0) -> None:
        """Until every service heard from has sent its last words (its STOPPING heartbeat, the
        last message a service sends): nothing more of the session is in flight."""
        deadline = time.monotonic() + timeout_s
        while True:
            beats = self.get("heartbeat")
            missing = ({b.service for b in beats}
                       - {b.service for b in beats if b.state is ServiceState.STOPPING})
            if beats and not missing:
                return
            assert time.monotonic() < deadline, (
                f"no last heartbeat within {timeout_s:g} s from {sorted(missing) or 'anyone'}")
            time.sleep(0.02)


@contextmanager
def recording(port: int, vehicle_id: str) -> Iterator[tuple[Recorder, ZenohBus]]:
    """Listen on tcp/127.0.0.1:PORT (pass `--connect` to the processes under test)."""
    recorder = Recorder()
    config = build_config(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",)))
    with ZenohBus(config, vehicle_id) as bus:
        for topic in (PILOT_COMMAND, IMU, MOTOR_COMMAND, CONTROLLER_STATUS, SIM_TRUTH, HEARTBEAT):
            bus.subscribe(topic, recorder.on(topic.name))
        yield recorder, bus


def record_sim(vehicle_id: str, *sim_args: str, timeout_s: float = 90.0) -> Recorder:
    """Run `blimp sim SIM_ARGS` to its end with a recorder attached; the sim must exit 0."""
    from tests.helpers.procs import BLIMP, free_port, spawn

    port = free_port()
    with recording(port, vehicle_id) as (rec, _bus):
        with spawn(*BLIMP, "sim", "--vehicle-id", vehicle_id,
                   "--connect", f"tcp/127.0.0.1:{port}", *sim_args) as proc:
            out, _ = proc.communicate(timeout=timeout_s)
            assert proc.returncode == 0, out
        rec.wait_last_words()
    return rec
