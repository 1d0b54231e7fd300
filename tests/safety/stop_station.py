"""A second ground station in its own process: sends a StopCommand for each line on stdin.

    python -m tests.safety.stop_station VEHICLE ENDPOINT...

Connects to the given endpoints (explicit, no scouting), prints `READY` once it has heard a
controller status (so its put reaches the controller), then for each stdin line `disarm` or
`terminate` publishes one stop and prints `SENT <host monotonic s>` just before the put
(CLOCK_MONOTONIC is one clock for every process of the machine, so the test can compare it
with its own arrival times). Exits at end of input.
"""

from __future__ import annotations

import sys

from services.common.zenoh_config import ZenohSettings
from services.stop_client import StopStation


def main() -> int:
    vehicle, endpoints = sys.argv[1], tuple(sys.argv[2:])
    with StopStation(vehicle, ZenohSettings(connect=endpoints)) as station:
        if station.wait_status(lambda _s: True, 30.0) is None:
            print("NO-STATUS", flush=True)
            return 1
        print("READY", flush=True)
        for line in sys.stdin:
            action = line.strip()
            if action not in ("disarm", "terminate"):
                continue
            sent = station.put(action, f"second station's {action} (test)")
            print(f"SENT {sent:.6f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
