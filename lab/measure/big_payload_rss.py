"""Does a bare zenoh-python subscriber's memory grow with large payloads? (not a test)

`python -m lab.measure.big_payload_rss [SIZE_BYTES] [PER_ROUND]`: this process subscribes with a
callback that only reads the payload's length; a sender process puts PER_ROUND payloads of
SIZE_BYTES, four rounds; the subscriber's RSS is printed after each round. No code of this
project is involved beyond picking a free port.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import zenoh


def rss_mb() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) // 1024
    return -1


def config(key: str, endpoint: str) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5(key, json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return c


def send(endpoint: str, size: int, count: int) -> None:
    with zenoh.open(config("connect/endpoints", endpoint)) as session:
        time.sleep(1.0)
        pub = session.declare_publisher("big/payload",
                                        congestion_control=zenoh.CongestionControl.BLOCK)
        for _ in range(count):
            pub.put(b"x" * size)
        time.sleep(1.0)


def main() -> None:
    from services.sim import free_tcp_port

    size = int(sys.argv[1]) if len(sys.argv) > 1 else 4_000_000
    per_round = int(sys.argv[2]) if len(sys.argv) > 2 else 40
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    received = [0]
    with zenoh.open(config("listen/endpoints", endpoint)) as session:
        def on_sample(sample: zenoh.Sample) -> None:
            received[0] += len(sample.payload) > 0

        session.declare_subscriber("big/payload", on_sample)
        print(f"payload {size} B x {per_round} per round; RSS at start {rss_mb()} MB")
        for r in range(4):
            subprocess.run([sys.executable, "-m", "lab.measure.big_payload_rss", "--send",
                            endpoint, str(size), str(per_round)], env={**os.environ}, check=True,
                           timeout=120)
            print(f"round {r}: received {received[0]}, RSS {rss_mb()} MB")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--send":
        send(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
    else:
        main()
