"""Onboard probe for the link-cut test (runs on the "SBC", i.e. in the test's network namespace).

    python -m tests.deploy.onboard_probe ENDPOINT VEHICLE_ID SECONDS OUT.jsonl

A Zenoh client of the onboard router: writes one JSON line per IMU sample, motor command and
controller status it receives, with the host's monotonic arrival time (the same clock as the
test process: CLOCK_MONOTONIC is not namespaced), then exits after SECONDS.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import zenoh

from schemas.controller import ControllerStatus
from schemas.topics import CONTROLLER_STATUS, IMU, MOTOR_COMMAND


def main() -> int:
    endpoint, vehicle_id, seconds, out_path = sys.argv[1:5]
    lines: list[str] = []
    lock = threading.Lock()

    def record(kind: str, **extra: object) -> None:
        line = json.dumps({"kind": kind, "t": time.monotonic(), **extra})
        with lock:
            lines.append(line)

    def on_status(sample: zenoh.Sample) -> None:
        status = ControllerStatus.model_validate_json(sample.payload.to_bytes())
        record("status", mode=status.flight_mode.value, armed=status.armed,
               failsafe=status.failsafe.value, stamp=status.header.stamp_s)

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("connect/timeout_ms", "-1")
    config.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(config) as session:
        subs = [
            session.declare_subscriber(IMU.key(vehicle_id), lambda s: record("imu")),
            session.declare_subscriber(MOTOR_COMMAND.key(vehicle_id), lambda s: record("motor")),
            session.declare_subscriber(CONTROLLER_STATUS.key(vehicle_id), on_status),
        ]
        record("ready")
        time.sleep(float(seconds))  # the probe's span: it records what arrives for this long
        for sub in subs:
            sub.undeclare()
    with lock, open(out_path, "w") as out:
        out.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
