"""Closed-loop harness: the pure HybridController flying the physics model in one process, fixed dt.

The IMU is the physics package's ImuModel (gondola IMU: biased noisy gyro, specific force, fused
attitude with ~1 degree noise), or its ideal variant. Deterministic for a given seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from schemas.common import Header, Mode
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.params import ControllerParams
from services.controller.step import ControllerStep
from services.driver.physics.imu import ImuModel
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState

Sticks = tuple[float, float, float, float]
"""(surge, sway, heave, yaw)."""

CONTROL_DT_S = 0.01
PHYSICS_SUBSTEPS = 2


@dataclass
class LoopResult:
    """Time series of one closed-loop run, sampled at each control step."""

    t_s: np.ndarray
    euler_rad: np.ndarray
    """(K, 3) true roll, pitch, yaw."""
    rate_rad_s: np.ndarray
    """(K, 3) true body rates."""
    velocity_m_s: np.ndarray
    """(K, 3) true body velocity."""
    steps: list[ControllerStep] = field(repr=False)

    @property
    def pitch_rad(self) -> np.ndarray:
        return self.euler_rad[:, 1]

    @property
    def yaw_rad(self) -> np.ndarray:
        return np.unwrap(self.euler_rad[:, 2])

    @property
    def omega_z_rad_s(self) -> np.ndarray:
        return self.rate_rad_s[:, 2]

    def window(self, t0_s: float, t1_s: float) -> np.ndarray:
        return (self.t_s >= t0_s - 1e-9) & (self.t_s < t1_s - 1e-9)


def run_closed_loop(
    sticks_at: Callable[[float], Sticks],
    duration_s: float,
    mode: Mode = Mode.ASSIST,
    params: ControllerParams | None = None,
    vehicle: VehicleParams | None = None,
    state0: BlimpState | None = None,
    noisy_imu: bool = False,
    fused_attitude: bool = True,
    seed: int = 0,
) -> LoopResult:
    """Arm at t = 0 (sticks neutral), then fly `sticks_at(t)` for `duration_s` in `mode`."""
    vehicle = vehicle or VehicleParams()
    ctrl = HybridController(vehicle, params or ControllerParams(), initial_mode=mode)
    model = BlimpModel(vehicle)
    imu_model = ImuModel(vehicle, seed=seed, ideal=not noisy_imu)
    state = state0 if state0 is not None else BlimpState.make()
    n = round(duration_s / CONTROL_DT_S)
    ts, eul, rates, vels, steps = [], [], [], [], []
    cmd = np.zeros(6)
    for k in range(n + 1):
        t = k * CONTROL_DT_S
        reading = imu_model.sample(state, model.nu_dot(state))
        imu = ImuSample(
            header=Header(source="driver", seq=k, stamp_s=t),
            gyro_rad_s=reading.gyro_rad_s,
            accel_m_s2=reading.accel_m_s2,
            attitude=reading.attitude if fused_attitude else None,
        )
        s = (0.0, 0.0, 0.0, 0.0) if k == 0 else sticks_at(t)
        pilot = PilotCommand(
            header=Header(source="pilot", seq=k, stamp_s=t),
            surge_norm=s[0],
            sway_norm=s[1],
            heave_norm=s[2],
            yaw_norm=s[3],
            arm=True,
        )
        step = ctrl.step(t, imu, pilot, 0.0)
        cmd = np.array(step.throttle_norm if step.armed else (0.0,) * 6)
        ts.append(t)
        eul.append(state.euler_rad)
        rates.append(state.w_rad_s.copy())
        vels.append(state.v_m_s.copy())
        steps.append(step)
        for _ in range(PHYSICS_SUBSTEPS):
            state = model.step(state, cmd, CONTROL_DT_S / PHYSICS_SUBSTEPS)
    return LoopResult(np.array(ts), np.array(eul), np.array(rates), np.array(vels), steps)


SWING_PERIOD_S = 1.43
"""The GT-MAB's free swing period (0.70 Hz, physics.md)."""


def swing_amplitude_rad(result: LoopResult, t0_s: float, t1_s: float) -> float:
    """Half the peak-to-peak pitch over [t0, t1) around its one-swing-period moving average.

    The moving average is the slow balance (speed build-up, integrator); what is left is the
    swing the pilot sees.
    """
    k = round(SWING_PERIOD_S / CONTROL_DT_S)
    p = result.pitch_rad
    padded = np.pad(p, (k // 2, k - 1 - k // 2), mode="edge")
    trend = np.convolve(padded, np.ones(k) / k, mode="valid")
    x = (p - trend)[result.window(t0_s, t1_s)]
    return float(0.5 * (x.max() - x.min()))


def constant(sticks: Sticks, start_s: float = 0.0) -> Callable[[float], Sticks]:
    """Sticks held from `start_s` on, neutral before."""

    def f(t: float) -> Sticks:
        return sticks if t >= start_s - 1e-9 else (0.0, 0.0, 0.0, 0.0)

    return f


def degrees(x: float) -> float:
    return math.degrees(x)
