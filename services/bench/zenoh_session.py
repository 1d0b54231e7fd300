"""`blimp bench`: the speed figures quoted in the README, measured here and now.

In process: physics real-time factor (one blimp, a batch of 256), controller step time. Over real
Zenoh processes: lockstep real-time factor of a whole `blimp sim --lockstep`, and the controller
service's added latency from IMU arrival to motor command (p50/p99), read from ControllerStatus.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

from schemas.topics import CONTROLLER_STATUS
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from services.sim import free_tcp_port


def _sim_over_zenoh(args: list[str], timeout_s: float,
                    on_status: Callable[[Any, str], None] | None = None) -> float:
    """Run `blimp sim ARGS` with a subscriber attached; returns the wall time of the run."""
    port = free_tcp_port()
    config = build_config(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",)))
    with ZenohBus(config, "bench") as bus:
        if on_status is not None:
            bus.subscribe(CONTROLLER_STATUS, on_status)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "services.cli", "sim", "--vehicle-id", "bench",
                        "--no-telemetry", "--connect", f"tcp/127.0.0.1:{port}", *args],
                       check=True, timeout=timeout_s, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        return time.perf_counter() - start


def lockstep_bench(sim_seconds: float = 30.0) -> dict[str, float]:
    wall = _sim_over_zenoh(["--lockstep", "--duration", str(sim_seconds)], timeout_s=300)
    return {"sim_s": sim_seconds, "wall_s": wall, "realtime_factor": sim_seconds / wall}


def latency_bench(seconds: float = 15.0) -> dict[str, float]:
    latencies: list[float] = []

    def on_status(status: Any, _key: str) -> None:
        if status.step_latency_s is not None:
            latencies.append(status.step_latency_s)

    _sim_over_zenoh(["--duration", str(seconds)], timeout_s=120, on_status=on_status)
    latencies.sort()
    if not latencies:
        raise RuntimeError("no controller status received")
    return {"samples": float(len(latencies)),
            "p50_us": 1e6 * statistics.median(latencies),
            "p99_us": 1e6 * latencies[int(0.99 * (len(latencies) - 1))]}


def run_all(quick: bool = False) -> dict[str, dict[str, float]]:
    from services.controller.bench import run_controller_bench
    from services.driver.physics.bench import run_physics_bench

    results: dict[str, dict[str, float]] = {
        "physics": run_physics_bench(),
        "controller_step": run_controller_bench(),
        "lockstep_zenoh": lockstep_bench(10.0 if quick else 30.0),
        "controller_service_latency": latency_bench(8.0 if quick else 15.0),
    }
    try:
        from services.telemetry.bench import run_telemetry_bench

        results["telemetry"] = run_telemetry_bench()
    except ImportError:
        pass
    return results
