"""The telemetry bench's publisher, in its own process so it does not share the telemetry
pipeline's interpreter (and GIL) with what it measures.

Protocol with the parent (lab.bench.telemetry): prints `ready` once its session is open;
reads one line from stdin, the CLOCK_MONOTONIC time t0 of the session start; publishes every
message at t0 + its session time (real time) or back to back (`--max`); prints one JSON line
(published count, lateness percentiles) and exits.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

from lab.telemetry.synthetic import synthetic_events
from schemas.codec import encode
from schemas.topics import IMU
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config


def traffic(duration_s: float, vehicles: Sequence[str], imu_rate_hz: float,
            status_rate_hz: float, with_truth: bool
            ) -> list[tuple[float, str, bytes, tuple[str, int] | None]]:
    """(session time, key, payload, (vehicle, seq) of an IMU sample) of a session, in order."""
    out = []
    for t, topic, key, message in synthetic_events(duration_s, tuple(vehicles), imu_rate_hz,
                                                   status_rate_hz, truth=with_truth):
        imu_id = (key.split("/")[1], message.header.seq) if topic.name == IMU.name else None
        out.append((t, key, encode(message), imu_id))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--duration", type=float, required=True)
    parser.add_argument("--vehicles", required=True, help="Comma-separated vehicle ids.")
    parser.add_argument("--imu-rate", type=float, default=200.0)
    parser.add_argument("--status-rate", type=float, default=200.0)
    parser.add_argument("--no-truth", action="store_true")
    parser.add_argument("--max", action="store_true", help="Back to back, not real time.")
    args = parser.parse_args(argv)
    messages = traffic(args.duration, args.vehicles.split(","), args.imu_rate,
                       args.status_rate, not args.no_truth)
    config = build_config(ZenohSettings(connect=(args.connect,)))
    late_s: list[float] = []
    with ZenohBus(config, "bench") as bus:
        print("ready", flush=True)
        t0 = float(sys.stdin.readline())
        for stamp, key, payload, _ in messages:
            if not args.max:
                ahead = t0 + stamp - time.monotonic()
                if ahead > 0.0005:
                    time.sleep(ahead)
                late_s.append(max(0.0, time.monotonic() - (t0 + stamp)))
            bus.put_raw(key, payload)
        time.sleep(0.3)  # zenoh has no flush: let the last samples leave before closing
    late_s.sort()

    def q(f: float) -> float:
        return late_s[min(len(late_s) - 1, round(f * (len(late_s) - 1)))] if late_s else 0.0

    print(json.dumps({"published": len(messages), "late_p50_ms": 1e3 * q(0.5),
                      "late_p99_ms": 1e3 * q(0.99), "late_max_ms": 1e3 * q(1.0)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
