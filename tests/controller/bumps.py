"""Bumps at a mode switch or a live parameter set, measured on the closed loop.

The pure `HybridController` flies the physics model (its motor lag included) with a held stick
until the motion is steady, then the flight mode is switched (or a parameter is set) with the
stick unchanged. What the motors are told is read back from the throttle itself (the vehicle's
allocation matrix: planar force Fx, Fy and yaw torque Mz).

The measure, per quantity (Mz, and the planar force along the stick's own direction Fx):
- the steady band of the old mode: min..max over the last `BAND_S` before the switch;
- the steady band of the new mode: min..max over `BAND_S` of a separate flight in the new mode
  alone with the same stick, after the same settling time (an assisted mode's band includes its
  bang-bang, which is its steady behaviour);
- the jump: over the first `AFTER_STEPS` steps after the change, the largest distance of the
  command outside the hull of the two bands. A switch may move the command from what the old
  mode delivered to what the new one delivers; a jolt goes past both (issue 20: CONTINUOUS ->
  ASSIST_TURN mid-turn gave full reverse yaw torque while both modes hold a positive one).
The stick does not change at the switch, so the stick's own change asks for nothing.

Run `python -m tests.controller.bumps` for the table (one line per ordered pair and condition).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from schemas.common import Header, Mode
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams, allocation_matrix, command_to_thrust_n
from services.controller.core import HybridController
from services.controller.params import ControllerParams, apply_param_update
from services.driver.physics.imu import ImuModel
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState

CONTROL_DT_S = 0.01
SETTLE_S = 12.0
"""Held-stick flight before the change: the slowest mode's turn is steady well before this."""
BAND_S = 2.0
"""Steady band length: over one swing period and several windows."""
AFTER_STEPS = 10

CONDITIONS: dict[str, tuple[float, float, float, float]] = {
    "turn": (0.0, 0.0, 0.0, 0.8),   # a held yaw stick (issue 20's 0.8)
    "surge": (0.8, 0.0, 0.0, 0.0),  # a held surge stick
}


def flight_modes() -> tuple[Mode, ...]:
    """The selectable flight modes (read from the enum so a new one is measured too)."""
    try:
        from services.controller.modes import FLIGHT_MODES
    except ImportError:  # pragma: no cover - the mode table
        from schemas.flight_modes import SELECTABLE as FLIGHT_MODES  # type: ignore[no-redef]
    return tuple(m for m in Mode if m in FLIGHT_MODES)


@dataclass(frozen=True)
class Jump:
    """The worst jump of one change, N m and N (0: within the hull of the two steady bands)."""

    mz_n_m: float
    fx_n: float
    mz_from_new_n_m: float
    """The largest distance from the new mode's own steady band alone (reported, not judged)."""
    fx_from_new_n: float


class _Flight:
    """One closed-loop flight, step by step, with changes applied between steps."""

    def __init__(self, mode: Mode, params: ControllerParams, vehicle: VehicleParams) -> None:
        self.vehicle = vehicle
        self.ctrl = HybridController(vehicle, params, initial_mode=mode)
        self.model = BlimpModel(vehicle)
        self.imu_model = ImuModel(vehicle, seed=0, ideal=True)
        self.state = BlimpState.make()
        self.k = 0
        self.alloc = allocation_matrix(vehicle)
        self.request: Mode | None = None

    def step(self, sticks: tuple[float, float, float, float]) -> tuple[float, float]:
        """One control step; returns the commanded (Mz, Fx) read back from the throttle."""
        t = self.k * CONTROL_DT_S
        reading = self.imu_model.sample(self.state, self.model.nu_dot(self.state))
        imu = ImuSample(header=Header(source="driver", seq=self.k, stamp_s=t),
                        gyro_rad_s=reading.gyro_rad_s, accel_m_s2=reading.accel_m_s2,
                        attitude=reading.attitude)
        s = (0.0, 0.0, 0.0, 0.0) if self.k == 0 else sticks
        pilot = PilotCommand(header=Header(source="pilot", seq=self.k, stamp_s=t),
                             surge_norm=s[0], sway_norm=s[1], heave_norm=s[2], yaw_norm=s[3],
                             arm=self.k == 0, mode_request=self.request)
        out = self.ctrl.step(t, imu, pilot, 0.0)
        throttle = np.asarray(out.throttle_norm, dtype=float)
        self.model_step(throttle)
        wrench = self.alloc @ command_to_thrust_n(self.vehicle, throttle)
        self.k += 1
        return float(wrench[5]), float(wrench[0])

    def model_step(self, throttle: np.ndarray) -> None:
        for _ in range(2):
            self.state = self.model.step(self.state, throttle, CONTROL_DT_S / 2)


def _fly(flight: _Flight, sticks: tuple[float, float, float, float], seconds: float
         ) -> np.ndarray:
    return np.array([flight.step(sticks) for _ in range(round(seconds / CONTROL_DT_S))])


def _band(series: np.ndarray) -> np.ndarray:
    """(2, 2): rows min/max, columns Mz/Fx."""
    return np.stack([series.min(axis=0), series.max(axis=0)])


def _outside(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(lo - values, values - hi), 0.0).max(axis=0)


_steady_cache: dict[tuple[Mode, str, object], np.ndarray] = {}


def steady_band(mode: Mode, condition: str, params: ControllerParams | None = None,
                vehicle: VehicleParams | None = None) -> np.ndarray:
    params = params or ControllerParams()
    key = (mode, condition, params)
    if key not in _steady_cache:
        flight = _Flight(mode, params, vehicle or VehicleParams())
        sticks = CONDITIONS[condition]
        _fly(flight, sticks, SETTLE_S - BAND_S)
        _steady_cache[key] = _band(_fly(flight, sticks, BAND_S))
    return _steady_cache[key]


def _jump(before: np.ndarray, after: np.ndarray, new_band: np.ndarray) -> Jump:
    old_band = _band(before)
    lo = np.minimum(old_band[0], new_band[0])
    hi = np.maximum(old_band[1], new_band[1])
    hull = _outside(after, lo, hi)
    alone = _outside(after, new_band[0], new_band[1])
    return Jump(float(hull[0]), float(hull[1]), float(alone[0]), float(alone[1]))


def switch_jump(old: Mode, new: Mode, condition: str,
                params: ControllerParams | None = None) -> Jump:
    """Fly `old` with the condition's stick until steady, switch to `new`; the worst jump."""
    params = params or ControllerParams()
    vehicle = VehicleParams()
    flight = _Flight(old, params, vehicle)
    sticks = CONDITIONS[condition]
    _fly(flight, sticks, SETTLE_S - BAND_S)
    before = _fly(flight, sticks, BAND_S)
    flight.request = new
    after = _fly(flight, sticks, AFTER_STEPS * CONTROL_DT_S)
    return _jump(before, after, steady_band(new, condition, params, vehicle))


def param_jump(mode: Mode, condition: str, values: dict[str, object],
               params: ControllerParams | None = None) -> Jump:
    """Fly `mode` until steady, set `values` live; the worst jump against the new gains."""
    params = params or ControllerParams()
    new_params = apply_param_update(params, values)
    vehicle = VehicleParams()
    flight = _Flight(mode, params, vehicle)
    sticks = CONDITIONS[condition]
    _fly(flight, sticks, SETTLE_S - BAND_S)
    before = _fly(flight, sticks, BAND_S)
    flight.ctrl.set_params(new_params)
    after = _fly(flight, sticks, AFTER_STEPS * CONTROL_DT_S)
    return _jump(before, after, steady_band(mode, condition, new_params, vehicle))


PARAM_SETS: tuple[dict[str, object], ...] = (
    {"balancing.kp_n_per_rad": 0.61},  # issue 20's tweak
    {"stabiliser.deadband_rad_s": 0.03},
    {"continuous.yaw_rate_kp_n_m_s_per_rad": 0.02},
    {"turn.yaw_kp_n_m_s_per_rad": 0.02},
)


def all_switches(each: Callable[[Mode, Mode, str, Jump], None] | None = None
                 ) -> dict[tuple[Mode, Mode, str], Jump]:
    out = {}
    for (old, new), condition in itertools.product(
            itertools.permutations(flight_modes(), 2), CONDITIONS):
        out[(old, new, condition)] = j = switch_jump(old, new, condition)
        if each:
            each(old, new, condition, j)
    return out


def main() -> None:
    mz_max = 0.0
    print("old -> new, condition: worst Mz jump N m, worst Fx jump N "
          "(beyond the hull of both steady bands) | from the new band alone")
    worst: dict[tuple[Mode, Mode], tuple[float, float]] = {}

    def show(old: Mode, new: Mode, condition: str, j: Jump) -> None:
        nonlocal mz_max
        mz_max = max(mz_max, j.mz_n_m)
        w = worst.get((old, new), (0.0, 0.0))
        worst[(old, new)] = (max(w[0], j.mz_n_m), max(w[1], j.fx_n))
        print(f"BUMP {old.value:>11} -> {new.value:<11} {condition:5}: mz {j.mz_n_m:.5f} "
              f"fx {j.fx_n:.4f} | {j.mz_from_new_n_m:.5f} {j.fx_from_new_n:.4f}", flush=True)

    all_switches(show)
    for mode, condition, values in itertools.product(flight_modes(), CONDITIONS, PARAM_SETS):
        j = param_jump(mode, condition, values)
        print(f"PARAM {mode.value:>11} {condition:5} {values}: mz {j.mz_n_m:.5f} "
              f"fx {j.fx_n:.4f}", flush=True)
    print("worst per pair (Mz N m / Fx N):")
    for (old, new), (mz, fx) in worst.items():
        print(f"PAIR {old.value} -> {new.value}: {mz:.4f} / {fx:.3f}")


if __name__ == "__main__":
    main()
