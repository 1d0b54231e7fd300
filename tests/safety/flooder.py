"""A raw-zenoh process that floods one key with the 2-byte payload `{}` as fast as it can:
`python -m tests.safety.flooder KEY SECONDS OUT ENDPOINT...`.

It waits until a subscriber of KEY is reachable (the flood would otherwise go nowhere), then puts
for SECONDS and writes to OUT (JSON) the number of puts, the host monotonic time of the first and
last, and the rate it reached.
"""

from __future__ import annotations

import json
import sys
import time

import zenoh


def main() -> None:
    key, seconds, out_path = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    config = zenoh.Config()
    config.insert_json5("connect/endpoints", json.dumps(sys.argv[4:]))
    config.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(config) as session:
        pub = session.declare_publisher(key)
        deadline = time.monotonic() + 30
        while not pub.matching_status.matching:
            if time.monotonic() > deadline:
                raise SystemExit(f"no subscriber of {key} reachable")
            time.sleep(0.05)
        put, payload = pub.put, b"{}"
        n = 0
        first = time.monotonic()
        end = first + seconds
        now = first
        while now < end:
            for _ in range(1000):
                put(payload)
            n += 1000
            now = time.monotonic()
    with open(out_path, "w") as f:
        json.dump({"key": key, "puts": n, "first_s": first, "last_s": now,
                   "rate_per_s": n / (now - first)}, f)
    print("done", flush=True)


if __name__ == "__main__":
    main()
