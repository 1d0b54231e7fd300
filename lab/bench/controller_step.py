"""Step-time benchmark of the pure controller, in process (the target: median <= 50 us).

The only controller module that reads a clock (time.perf_counter_ns), because measuring wall time
is its whole purpose. Inputs are built before timing: the figures are the cost of
`HybridController.step` alone, as the service calls it once per IMU sample.
"""

from __future__ import annotations

import math
import statistics
from time import perf_counter_ns

from schemas.common import Header, Mode
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.params import ControllerParams


def _inputs(n: int) -> list[tuple[float, ImuSample, PilotCommand]]:
    """A flight with windows opening, yaw torque, a spinning gyro and a tilted attitude."""
    out = []
    for k in range(n):
        t = 0.01 * k
        pitch = 0.05 * math.sin(4.4 * t)
        imu = ImuSample(
            header=Header(source="driver", seq=k, stamp_s=t),
            gyro_rad_s=(0.01 * math.cos(3.0 * t), 0.22 * math.cos(4.4 * t), 0.08 * math.sin(t)),
            accel_m_s2=(0.1, 0.0, -9.81),
            attitude=(math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0),
        )
        phase = (k // 37) % 4  # a new command every 0.37 s, some held, some at neutral
        surge, yaw = ((0.0, 0.0), (0.6, 0.0), (0.6, 0.8), (-0.3, -0.5))[phase]
        pilot = PilotCommand(
            header=Header(source="pilot", seq=k, stamp_s=t),
            surge_norm=surge,
            sway_norm=0.1 * surge,
            heave_norm=0.0 if phase == 0 else 0.2,
            yaw_norm=yaw,
            arm=True,
        )
        out.append((t, imu, pilot))
    return out


def _time_steps(mode: Mode, inputs: list[tuple[float, ImuSample, PilotCommand]]) -> list[float]:
    ctrl = HybridController(VehicleParams(), ControllerParams(), initial_mode=mode)
    step = ctrl.step
    times_us = []
    for t, imu, pilot in inputs:
        t0 = perf_counter_ns()
        out = step(t, imu, pilot, 0.0)
        times_us.append((perf_counter_ns() - t0) / 1000.0)
        if not out.armed:
            raise RuntimeError("bench flight must stay armed (sticks neutral at the start)")
    return times_us


def run_controller_bench(n_steps: int = 5000) -> dict[str, float]:
    """Median and p99 step time (us) per flight mode; 'median_us'/'p99_us' are ASSIST's."""
    inputs = _inputs(n_steps)
    result: dict[str, float] = {"n_steps": float(n_steps)}
    for mode in (Mode.ASSIST, Mode.MANUAL, Mode.CONTINUOUS):
        _time_steps(mode, inputs[:200])  # warm-up
        times = sorted(_time_steps(mode, inputs))
        result[f"{mode.value}_median_us"] = statistics.median(times)
        result[f"{mode.value}_p99_us"] = times[min(len(times) - 1, int(0.99 * len(times)))]
        result[f"{mode.value}_max_us"] = times[-1]
    result["median_us"] = result["assist_median_us"]
    result["p99_us"] = result["assist_p99_us"]
    return result


if __name__ == "__main__":
    for key, value in run_controller_bench().items():
        print(f"{key:24s} {value:10.1f}")
