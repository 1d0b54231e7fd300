"""A raw zenoh-python echo process: the baseline the control path is compared with.

No project code on the path: a callback subscriber on PING_KEY that puts the payload back on
PONG_KEY at once, with its own CLOCK_MONOTONIC arrival time written into bytes 8-16 (the
payload keeps its size), so the bench gets the one-way time too. Same QoS as the project's
command topics (interactive-high priority, blocking congestion control, express).

A second subscriber, on PING_MAILBOX_KEY, answers the same way through the bus's hand-off
(services.common.mailbox: zenoh's thread only offers the bytes, a consumer thread puts the
pong), so one run measures what that hand-off alone costs, without decoding or a control step.

    python -m lab.bench.raw_echo [--mode client] [--listen EP] [--connect EP]...
"""

from __future__ import annotations

import argparse
import json
import signal
import threading
import time

import zenoh

from services.common.mailbox import Mailbox

PING_KEY = "bench/raw/ping"
PING_MAILBOX_KEY = "bench/raw/ping-mailbox"
PONG_KEY = "bench/raw/pong"


def session_config(mode: str | None, listen: list[str], connect: list[str]) -> zenoh.Config:
    config = zenoh.Config()
    if mode:
        config.insert_json5("mode", json.dumps(mode))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def qos() -> dict[str, object]:
    return {"priority": zenoh.Priority.INTERACTIVE_HIGH,
            "congestion_control": zenoh.CongestionControl.BLOCK, "express": True}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mode", default=None)
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    args = parser.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with zenoh.open(session_config(args.mode, args.listen, args.connect)) as session:
        pong = session.declare_publisher(PONG_KEY, **qos())

        def on_ping(sample: zenoh.Sample) -> None:
            arrival_ns = time.monotonic_ns()
            data = sample.payload.to_bytes()
            pong.put(data[:8] + arrival_ns.to_bytes(8, "little") + data[16:])

        session.declare_subscriber(PING_KEY, on_ping)
        box = Mailbox(8)

        def on_mailbox_ping(sample: zenoh.Sample) -> None:
            box.offer((time.monotonic_ns(), sample.payload.to_bytes()))

        def consume() -> None:
            while (items := box.take_all()) is not None:
                for arrival_ns, data in items:
                    pong.put(data[:8] + arrival_ns.to_bytes(8, "little") + data[16:])

        consumer = threading.Thread(target=consume, name="mailbox-echo", daemon=True)
        consumer.start()
        session.declare_subscriber(PING_MAILBOX_KEY, on_mailbox_ping)
        while not stop.wait(0.2):
            pass
        box.close()
        consumer.join(timeout=2.0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
