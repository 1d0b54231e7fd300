"""Where the controller's event latency goes: the diagnostics behind the README's profile.

    python -m lab.bench.profile [segments|inbound|all]

- segments: a real ControllerNode on a real Zenoh session (one remote subscriber for the motor
  command and the status), fed IMU samples 0.3 s of vehicle time apart and a stick event after
  each; medians of the whole `on_pilot` handler, its control step, and the motor command's
  `put`, timed around each (event steps only).
- inbound: a latency run (peers) whose controller process is started with `on_pilot` wrapped to
  record arrival - the pilot header's stamp (CLOCK_MONOTONIC, one clock for all processes):
  the pilot command's one-way time into the controller's handler, beside raw zenoh one way.

Diagnostics, not figures with targets: `blimp bench latency` is the measurement.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

_WRAPPER = r'''
import atexit, json, sys, time
import services.controller.service as S
arrivals = []
original = S.ControllerNode.on_pilot
def on_pilot(self, message, key):
    arrivals.append(time.monotonic() - message.header.stamp_s)
    return original(self, message, key)
S.ControllerNode.on_pilot = on_pilot
atexit.register(lambda: json.dump(arrivals, open(OUT, "w")))
sys.argv = ["blimp"] + sys.argv[1:]
from services.cli import main
main()
'''


def segments(n: int = 3000) -> dict[str, float]:
    from schemas.common import Header, Mode
    from schemas.imu import ImuSample
    from schemas.pilot import PilotCommand
    from schemas.topics import CONTROLLER_STATUS, MOTOR_COMMAND
    from services.common.bus import ZenohBus
    from services.common.runtime import ServiceRuntime
    from services.common.zenoh_config import ZenohSettings, build_config
    from services.controller.service import ControllerConfig, ControllerNode
    from services.sim import free_tcp_port

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with ZenohBus(build_config(ZenohSettings(listen=(endpoint,))), "prof") as bus, \
            ZenohBus(build_config(ZenohSettings(connect=(endpoint,))), "prof") as other:
        other.subscribe(MOTOR_COMMAND, lambda _m, _k: None)
        other.subscribe(CONTROLLER_STATUS, lambda _m, _k: None)
        node = ControllerNode(ControllerConfig(vehicle_id="prof", initial_mode=Mode.MANUAL), bus,
                              ServiceRuntime(bus, "controller"))
        time.sleep(1.0)

        def imu(seq: int, stamp: float) -> ImuSample:
            return ImuSample(header=Header(source="driver", seq=seq, stamp_s=stamp),
                             gyro_rad_s=(0.0, 0.0, 0.0), accel_m_s2=(0.0, 0.0, -9.81),
                             attitude=(1.0, 0.0, 0.0, 0.0))

        def pilot(seq: int, surge: float, arm: bool) -> PilotCommand:
            return PilotCommand(header=Header(source="pilot", seq=seq, stamp_s=time.monotonic()),
                                surge_norm=surge, arm=arm)

        node.on_imu(imu(1, 1.0), "k")
        for seq, arm in enumerate((False, True)):
            node.on_pilot(pilot(seq, 0.0, arm), "k")
        node.on_imu(imu(2, 1.01), "k")
        timings: dict[str, list[int]] = {"on_pilot": [], "control_step": [], "motor_put": []}
        step, put = node.core.step, node.motor_pub.put
        in_event = [False]  # time the event path only, not the IMU steps between events

        def timed_step(*args: Any) -> Any:
            t0 = time.perf_counter_ns()
            out = step(*args)
            if in_event[0]:
                timings["control_step"].append(time.perf_counter_ns() - t0)
            return out

        def timed_put(message: Any) -> None:
            t0 = time.perf_counter_ns()
            put(message)
            if in_event[0]:
                timings["motor_put"].append(time.perf_counter_ns() - t0)

        node.core.step = timed_step  # type: ignore[method-assign]
        node.motor_pub.put = timed_put  # type: ignore[method-assign]
        inner = []
        events = 0
        for k in range(n):
            # 0.3 s of vehicle time between events: the stick has settled, so -0.5 <-> +0.5 is
            # a new movement each time (an event the controller acts on at once).
            node.on_imu(imu(3 + k, 1.01 + 0.3 * (k + 1)), "k")
            steps_before = node.runtime.counters["event_steps"]
            message = pilot(10 + k, 0.5 if k % 2 else -0.5, True)
            in_event[0] = True
            t0 = time.perf_counter_ns()
            node.on_pilot(message, "k")
            elapsed = time.perf_counter_ns() - t0
            in_event[0] = False
            if node.runtime.counters["event_steps"] > steps_before:
                events += 1
                timings["on_pilot"].append(elapsed)
                assert node.last_status is not None
                inner.append(node.last_status.step_latency_s or 0.0)
            time.sleep(0.003)
        if events < n // 2:
            raise RuntimeError(f"only {events} of {n} stick steps were events")
        if not node.last_motor.armed:
            raise RuntimeError("the profiled controller must fly armed")
    out = {f"{k}_p50_us": statistics.median(v) / 1e3 for k, v in timings.items()}
    out["arrival_to_motor_put_p50_us"] = 1e6 * statistics.median(inner)
    out["events"] = events
    return out


def inbound(samples: int = 300) -> dict[str, float]:
    import lab.bench.processes as processes
    from lab.bench.latency import measure_topology, summary_ms

    with tempfile.TemporaryDirectory(prefix="blimp-profile-") as tmp:
        out = Path(tmp) / "arrivals.json"
        wrapper = f"OUT = {str(out)!r}\n{_WRAPPER}"
        start_blimp = processes.Children.start_blimp

        def patched(self: Any, name: str, *args: str) -> Any:
            if name == "controller":
                return self.start(name, [sys.executable, "-c", wrapper, *args])
            return start_blimp(self, name, *args)

        processes.Children.start_blimp = patched  # type: ignore[method-assign]
        try:
            r = measure_topology("peers", samples)
        finally:
            processes.Children.start_blimp = start_blimp  # type: ignore[method-assign]
        arrivals = json.loads(out.read_text())[20:]
    one_way = summary_ms([round(a * 1e9) for a in arrivals])
    return {"pilot_put_to_on_pilot_p50_ms": one_way["p50_ms"],
            "pilot_put_to_on_pilot_p99_ms": one_way["p99_ms"],
            "ours_p50_ms": r["ours"]["p50_ms"], "controller_inner_p50_ms":
            r["controller_inner"]["p50_ms"], "raw_echo_p50_ms": r["raw_echo"]["p50_ms"],
            "raw_mailbox_echo_p50_ms": r["raw_mailbox_echo"]["p50_ms"],
            "raw_one_way_p50_ms": r["raw_one_way"]["p50_ms"]}


def main(argv: list[str]) -> int:
    from lab.bench.machine import load_average

    which = argv[0] if argv else "all"
    if which not in ("segments", "inbound", "all"):
        print("usage: python -m lab.bench.profile [segments|inbound|all]", file=sys.stderr)
        return 2
    report: dict[str, Any] = {"load_start": load_average()}
    if which in ("segments", "all"):
        report["segments"] = segments()
    if which in ("inbound", "all"):
        report["inbound"] = inbound()
    report["load_end"] = load_average()
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
