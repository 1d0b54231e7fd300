"""Measure the bus's hand-off cost: raw zenoh callback vs the typed bus callback, side by side.

`python -m lab.measure.handoff_latency [N]`: a sender process publishes N PilotCommands at
200 Hz, each stamped with time.monotonic() (one clock for all processes of the machine). This
process receives every sample twice, on a raw zenoh subscriber and on the typed bus subscriber of
the same session, and prints the one-way latency percentiles of each and their ratio. Not a test:
timings belong in a report, measured with the load next to them.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

from schemas.common import Header
from schemas.pilot import PilotCommand
from schemas.topics import PILOT_COMMAND
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config


def sender(port: int, count: int) -> None:
    config = build_config(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)))
    with ZenohBus(config, "lat") as bus:
        pub = bus.publisher(PILOT_COMMAND)
        time.sleep(1.0)
        for i in range(count):
            pub.put(PilotCommand(header=Header(source="pilot", seq=i, stamp_s=time.monotonic()),
                                 surge_norm=(i % 20) / 20))
            time.sleep(0.005)
        time.sleep(0.3)


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    from services.sim import free_tcp_port

    port = free_tcp_port()
    raw: list[float] = []
    typed: list[float] = []
    config = build_config(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",)))
    with ZenohBus(config, "lat") as bus:
        def on_raw(sample) -> None:  # noqa: ANN001
            now = time.monotonic()
            stamp = PilotCommand.model_validate_json(sample.payload.to_bytes()).header.stamp_s
            raw.append(now - stamp)

        def on_typed(message: PilotCommand, _key: str) -> None:
            typed.append(time.monotonic() - message.header.stamp_s)

        sub = bus.session.declare_subscriber(PILOT_COMMAND.key("lat"), on_raw)
        bus.subscribe(PILOT_COMMAND, on_typed)
        proc = subprocess.Popen([sys.executable, "-m", "lab.measure.handoff_latency", "--send",
                                 str(port), str(count)], env={**os.environ})
        proc.wait(timeout=count * 0.01 + 30)
        time.sleep(0.2)
        sub.undeclare()
    # The raw callback parses too (it needs the stamp); its arrival time is taken first.
    print(f"samples raw {len(raw)} typed {len(typed)}; load {os.getloadavg()[0]:.2f}")
    for name, vals in (("raw zenoh", raw), ("typed bus", typed)):
        print(f"{name:>10}: median {statistics.median(vals) * 1e6:7.0f} us  "
              f"p90 {pct(vals, 0.9) * 1e6:7.0f} us  p99 {pct(vals, 0.99) * 1e6:7.0f} us")
    print(f"ratio typed/raw: median {statistics.median(typed) / statistics.median(raw):.2f}  "
          f"p99 {pct(typed, 0.99) / pct(raw, 0.99):.2f}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--send":
        sender(int(sys.argv[2]), int(sys.argv[3]))
    else:
        main()
