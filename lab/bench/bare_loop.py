"""The floor under the onboard loop: a bare Python fixed-rate loop (sleep to an absolute deadline,
nothing else), run by `blimp bench rt` beside the same busy processes and with the same
scheduling as the services. What the services' loop period deviation cannot beat in Python.

    python -m lab.bench.bare_loop --rate 100 --seconds 5   (prints one JSON line)
"""

from __future__ import annotations

import argparse
import json
import time


def run(rate_hz: float, seconds: float) -> list[int]:
    """Wake-up times (monotonic ns) of a loop sleeping to absolute deadlines."""
    period_ns = round(1e9 / rate_hz)
    wakeups: list[int] = []
    deadline = time.monotonic_ns() + period_ns
    end = deadline + round(seconds * 1e9)
    while deadline < end:
        delay = deadline - time.monotonic_ns()
        if delay > 0:
            time.sleep(delay / 1e9)
        wakeups.append(time.monotonic_ns())
        deadline += period_ns
    return wakeups


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    print(json.dumps({"rate_hz": args.rate, "wakeups_ns": run(args.rate, args.seconds)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
