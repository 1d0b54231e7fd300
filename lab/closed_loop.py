"""The one closed loop of the tests and the lab: the product's plant and controller, stepped in
the order of a lockstep `blimp sim` session, in one process.

Per sample k at t = k IMU periods: the plant's truth, the pilot's command for it, the plant's
IMU sample, one controller step, then the motor command goes to the plant (`SimPlant.apply`:
its motor latency, then the model's first-order motor lag) and the plant advances one IMU
period. It is the driver's sim backend (`services/driver/sim_backend.py`) and the controller's
core without the bus, so a flight here is the flight a lockstep session flies.

`closed_loop` is the loop; `run_closed_loop` flies a stick schedule with it and returns the
time series the controller's closed-loop tests and `lab.measure.measure_laws` read
(`LoopResult`, `swing_amplitude_rad`). Pure: explicit time, no transport, no clock.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from schemas.common import Header, Mode
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from schemas.truth import VehicleTruth
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.events import NEUTRAL_STICKS, StickAxes
from services.controller.params import ControllerParams
from services.controller.step import ControllerStep
from services.driver.physics.state import BlimpState
from services.driver.plant import NEUTRAL, PlantConfig, SimPlant

PilotFn = Callable[[int, float, VehicleTruth], PilotCommand]
"""The pilot's command for sample k at t (s, sim time), given the truth there."""


@dataclass(frozen=True, slots=True)
class LoopStep:
    """One sample of the loop: what each service saw and did at t."""

    k: int
    t_s: float
    truth: VehicleTruth
    imu: ImuSample
    pilot: PilotCommand
    step: ControllerStep


def closed_loop(plant: SimPlant, controller: HybridController, pilot: PilotFn, *,
                fused_attitude: bool = True) -> Iterator[LoopStep]:
    """Fly until the caller stops iterating; each step's motor command is applied when the
    caller asks for the next one. `fused_attitude=False`: IMU samples carry no attitude (the
    controller's own estimate flies)."""
    k = 0
    while True:
        t = plant.time_s
        truth = VehicleTruth.model_construct(header=Header(source="driver", seq=k, stamp_s=t),
                                             **plant.truth())
        command = pilot(k, t, truth)
        reading = plant.imu_reading()
        imu = ImuSample(header=Header(source="driver", seq=k, stamp_s=t),
                        gyro_rad_s=reading.gyro_rad_s, accel_m_s2=reading.accel_m_s2,
                        attitude=reading.attitude if fused_attitude else None)
        step = controller.step(t, imu, command, 0.0)
        yield LoopStep(k, t, truth, imu, command, step)
        plant.apply(step.throttle_norm if step.armed else NEUTRAL)
        plant.advance()
        k += 1


# --- a stick schedule flown, as time series ---------------------------------------------------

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
    sticks_at: Callable[[float], StickAxes],
    duration_s: float,
    mode: Mode = Mode.ASSIST,
    params: ControllerParams | None = None,
    vehicle: VehicleParams | None = None,
    state0: BlimpState | None = None,
    noisy_imu: bool = False,
    fused_attitude: bool = True,
    seed: int = 0,
) -> LoopResult:
    """Arm at t = 0 (sticks neutral), then fly `sticks_at(t)` for `duration_s` in `mode`, on the
    product's plant (`PlantConfig(seed=seed)`; `state0` replaces its initial state; an ideal IMU
    unless `noisy_imu`)."""
    vehicle = vehicle or VehicleParams()
    plant = SimPlant(vehicle, PlantConfig(seed=seed, ideal_imu=not noisy_imu),
                     initial_state=state0)
    controller = HybridController(vehicle, params or ControllerParams(), initial_mode=mode)

    def pilot(k: int, t: float, truth: VehicleTruth) -> PilotCommand:
        s = NEUTRAL_STICKS if k == 0 else sticks_at(t)
        return PilotCommand(header=Header(source="pilot", seq=k, stamp_s=t), surge_norm=s[0],
                            sway_norm=s[1], heave_norm=s[2], yaw_norm=s[3], arm=True)

    n = round(duration_s / plant.imu_period_s)
    ts, eul, rates, vels, steps = [], [], [], [], []
    for sample in closed_loop(plant, controller, pilot, fused_attitude=fused_attitude):
        truth = sample.truth
        ts.append(sample.t_s)
        eul.append((truth.roll_rad, truth.pitch_rad, truth.yaw_rad))
        rates.append(truth.rate_body_rad_s)
        vels.append(truth.velocity_body_m_s)
        steps.append(sample.step)
        if sample.k >= n:
            break
    return LoopResult(np.array(ts), np.array(eul), np.array(rates), np.array(vels), steps)


SWING_PERIOD_S = 1.43
"""The GT-MAB's free swing period (0.70 Hz), s: what the physics model swings at."""


def swing_amplitude_rad(result: LoopResult, t0_s: float, t1_s: float) -> float:
    """Half the peak-to-peak pitch over [t0, t1) around its one-swing-period moving average.

    The moving average is the slow balance (speed build-up, integrator); what is left is the
    swing the pilot sees.
    """
    k = round(SWING_PERIOD_S / float(np.median(np.diff(result.t_s))))
    p = result.pitch_rad
    padded = np.pad(p, (k // 2, k - 1 - k // 2), mode="edge")
    trend = np.convolve(padded, np.ones(k) / k, mode="valid")
    x = (p - trend)[result.window(t0_s, t1_s)]
    return float(0.5 * (x.max() - x.min()))


def constant(sticks: StickAxes, start_s: float = 0.0) -> Callable[[float], StickAxes]:
    """The sticks held from `start_s` on, neutral before."""

    def f(t: float) -> StickAxes:
        return sticks if t >= start_s - 1e-9 else NEUTRAL_STICKS

    return f
