"""Real-time factor of the physics: one blimp, and a batch, stepped in-process at a fixed dt.

The only module of the physics package that reads a clock (time.perf_counter), because
measuring wall time is its whole purpose.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from lab.physics.batch import BatchBlimpModel
from services.common.vehicle import VehicleParams
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState

# A command with every motor working, so no term of the model is trivially zero.
BENCH_COMMAND_NORM = np.array([0.4, 0.35, 0.1, 0.05, 0.2, -0.1])


def _best_of(repeats: int, fn: Callable[[], None]) -> float:
    """Shortest wall time of `repeats` calls: the least disturbed by other load on the machine."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run_physics_bench(
    dt_s: float = 0.005,
    single_steps: int = 4000,
    batch_n: int = 256,
    batch_steps: int = 200,
    repeats: int = 3,
    params: VehicleParams | None = None,
) -> dict[str, float]:
    """Measure RK4 step cost; real-time factor = simulated seconds per wall-clock second."""
    p = params if params is not None else VehicleParams()
    single = BlimpModel(p)
    start = BlimpState.from_euler(pitch_rad=0.1, v_m_s=(0.2, 0.0, 0.0), w_rad_s=(0.0, 0.0, 0.3))

    def run_single() -> None:
        s = start
        for _ in range(single_steps):
            s = single.step(s, BENCH_COMMAND_NORM, dt_s)

    batch = BatchBlimpModel(p, n=batch_n)
    x0 = np.tile(start.x, (batch_n, 1))
    cmd = np.tile(BENCH_COMMAND_NORM, (batch_n, 1))

    def run_batch() -> None:
        x = x0
        for _ in range(batch_steps):
            x = batch.step(x, cmd, dt_s)

    single_s = _best_of(repeats, run_single)
    batch_s = _best_of(repeats, run_batch)
    single_step_s = single_s / single_steps
    batch_step_s = batch_s / batch_steps
    return {
        "dt_s": dt_s,
        "single_step_us": single_step_s * 1e6,
        "single_realtime_factor": dt_s / single_step_s,
        "batch_n": float(batch_n),
        "batch_step_us": batch_step_s * 1e6,
        "batch_step_per_vehicle_us": batch_step_s * 1e6 / batch_n,
        "batch_realtime_factor_aggregate": batch_n * dt_s / batch_step_s,
    }


if __name__ == "__main__":
    for key, value in run_physics_bench().items():
        print(f"{key:34s} {value:12.6g}")
