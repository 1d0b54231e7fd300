"""Container health check from the heartbeats: healthy when SERVICE's heartbeat says RUNNING.

    python3 deploy/container/healthcheck.py SERVICE [--connect tcp/router:7447] [--wait 3]

Opens a Zenoh client session to the router, listens to `blimp/*/health/SERVICE` and exits 0 on
the first heartbeat in state RUNNING (or DEGRADED: up, but say so), 1 when none comes within
--wait seconds (every service beats at 1 Hz) or the router cannot be reached.
"""

from __future__ import annotations

import argparse
import sys
import threading

import zenoh

from schemas.health import Heartbeat, ServiceState
from schemas.topics import HEARTBEAT

UP = (ServiceState.RUNNING, ServiceState.DEGRADED)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("service")
    parser.add_argument("--connect", default="tcp/router:7447")
    parser.add_argument("--wait", type=float, default=3.0, help="seconds to wait for a beat")
    args = parser.parse_args(argv)
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["{args.connect}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    seen = threading.Event()
    state: list[str] = []

    def on_sample(sample: zenoh.Sample) -> None:
        try:
            beat = Heartbeat.model_validate_json(sample.payload.to_bytes())
        except ValueError:
            return
        state.append(beat.state.value)
        if beat.state in UP:
            seen.set()

    try:
        with zenoh.open(config) as session:
            subscriber = session.declare_subscriber(
                HEARTBEAT.key("*", service=args.service), on_sample
            )
            ok = seen.wait(args.wait)
            subscriber.undeclare()
    except Exception as exc:  # noqa: BLE001 - any failure to reach the router is "unhealthy"
        print(f"unhealthy: {args.connect}: {str(exc).strip().splitlines()[0]}", file=sys.stderr)
        return 1
    if ok:
        print(f"healthy: {args.service} heartbeat {state[-1]}")
        return 0
    last = f" (last state {state[-1]})" if state else ""
    print(f"unhealthy: no running heartbeat of {args.service} in {args.wait:g}s{last}",
          file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
