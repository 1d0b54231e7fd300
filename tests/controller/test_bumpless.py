"""Bumpless mode switches and live parameter sets, measured on the closed loop.

Every ordered pair of flight modes, during a held turn and during a held surge, on the physics
model with its motor lag (tests/controller/bumps.py says exactly what is measured): the yaw
torque and planar force of the first 10 steps after the change stay within the hull of what the
old mode delivered and what the new one delivers in steady state, within the tolerances below.
The stick does not move at the change, so it asks for no change itself. `pytest -s` prints the
numbers (`BUMP` lines), as does `python -m tests.controller.bumps` for the whole table.
"""

from __future__ import annotations

import itertools

import pytest

from schemas.common import Header, Mode
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams
from tests.controller.bumps import CONDITIONS, PARAM_SETS, flight_modes, param_jump, switch_jump
from tests.controller.samples import imu

MIXER = Mixer(VehicleParams())
MZ_TOLERANCE_N_M = 0.15 * MIXER.mz_max_n_m
"""A rate mode joining the stick's rate at `transfer.yaw_accel_rad_s2` asks Iz a = 0.0006 N m
(a tenth of the yaw authority) beyond both steady states; the issue's jolt was 100 %."""
FX_TOLERANCE_N = 0.05 * MIXER.fx_max_n
"""The new balancing PID blended in over `transfer.feedback_blend_s` on the swing MANUAL leaves."""

PAIRS = list(itertools.permutations(flight_modes(), 2))


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize(("old", "new"), PAIRS, ids=[f"{a.value}-{b.value}" for a, b in PAIRS])
def test_a_switch_between_any_two_modes_is_bumpless(old, new, condition):
    jump = switch_jump(old, new, condition)
    print(f"BUMP {old.value} -> {new.value} {condition}: mz {jump.mz_n_m:.5f} N m, "
          f"fx {jump.fx_n:.4f} N")
    assert jump.mz_n_m <= MZ_TOLERANCE_N_M
    assert jump.fx_n <= FX_TOLERANCE_N


@pytest.mark.parametrize("values", PARAM_SETS, ids=[next(iter(v)) for v in PARAM_SETS])
@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("mode", flight_modes())
def test_a_live_parameter_set_is_bumpless(mode, condition, values):
    jump = param_jump(mode, condition, values)
    print(f"PARAM {mode.value} {condition} {values}: mz {jump.mz_n_m:.5f}, fx {jump.fx_n:.4f}")
    assert jump.mz_n_m <= MZ_TOLERANCE_N_M
    assert jump.fx_n <= FX_TOLERANCE_N


def _pilot(k: int, **kw) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", seq=k, stamp_s=k * 0.01), arm=True, **kw)


def test_continuous_to_assist_turn_mid_turn_keeps_turning_the_same_way():
    """Issue 20's case, pure core: turning at 0.35 rad/s with yaw stick 0.8 in CONTINUOUS, the
    switch to ASSIST_TURN used to give full reverse torque (its rate reference restarted at 0)."""
    c = HybridController(VehicleParams(), ControllerParams(), initial_mode=Mode.CONTINUOUS)
    gyro = (0.0, 0.0, 0.35)
    steps = [c.step(k * 0.01, imu(k * 0.01, gyro=gyro), _pilot(k, yaw_norm=0.8 if k else 0.0),
                    0.0) for k in range(300)]
    assert steps[-1].delivered_mz_n_m > 0.0
    after = [c.step(k * 0.01, imu(k * 0.01, gyro=gyro),
                    _pilot(k, yaw_norm=0.8, mode_request=Mode.ASSIST_TURN), 0.0)
             for k in range(300, 310)]
    assert all(s.flight_mode is Mode.ASSIST_TURN for s in after)
    # The IMU here holds 0.35 rad/s whatever the torque (no plant): the window's feedback on the
    # joining reference may push back a little, never the old full reverse authority.
    assert min(s.delivered_mz_n_m for s in after) > -0.1 * MIXER.mz_max_n_m
    assert after[0].rate_setpoint_rad_s == pytest.approx(0.35, abs=0.005)  # from the measured


def test_a_mode_that_refuses_to_enter_leaves_the_previous_one_flying(monkeypatch):
    c = HybridController(VehicleParams(), ControllerParams(), initial_mode=Mode.ASSIST)
    for k in range(20):
        c.step(k * 0.01, imu(k * 0.01), _pilot(k, surge_norm=0.3 if k else 0.0), 0.0)
    monkeypatch.setattr(c.law(Mode.MANUAL), "enter", lambda entry: "not today")
    s = c.step(0.2, imu(0.2), _pilot(20, surge_norm=0.3, mode_request=Mode.MANUAL), 0.0)
    assert s.flight_mode is Mode.ASSIST and s.motors_live
    assert s.refused == "manual refused: not today"
    assert s.throttle_norm != (0.0,) * 6
