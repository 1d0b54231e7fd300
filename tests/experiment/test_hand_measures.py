"""The hand's two measures, read from motor commands alone (lab/experiment/hand_measures.py)."""

from __future__ import annotations

import numpy as np

from lab.experiment.hand_measures import (
    LIGHT_YAW_NORM,
    idle_while_steady_share,
    opposing_torque_share,
    steady_sticks,
    yaw_torque_n_m,
)
from services.common.vehicle import VehicleParams
from services.controller.mixer import Mixer

VEHICLE = VehicleParams()


def _throttle(mz_n_m: float, fx_n: float = 0.0) -> tuple[float, ...]:
    return Mixer(VEHICLE).mix(fx_n, 0.0, 0.0, mz_n_m).throttle_norm


def test_the_yaw_torque_is_read_back_from_the_motor_commands():
    mixer = Mixer(VEHICLE)
    for mz in (0.003, -0.002, 0.0):
        got = yaw_torque_n_m(VEHICLE, np.array([_throttle(mz, 0.02)]))[0]
        assert abs(got - mz) < 1e-6 * mixer.mz_max_n_m + 1e-9


def test_opposing_counts_only_a_deflected_stick_and_a_torque_against_it():
    throttle = np.array([_throttle(-0.003), _throttle(0.003), _throttle(-0.003), _throttle(0.0)])
    yaw = np.array([0.5, 0.5, 0.1, -0.6])
    armed = np.ones(4, dtype=bool)
    # deflected: samples 0, 1, 3; against: sample 0 only (3 has no torque at all)
    assert opposing_torque_share(VEHICLE, throttle, yaw, armed) == 1 / 3
    assert opposing_torque_share(VEHICLE, throttle, np.zeros(4), armed) is None
    # the sensitivity figure also counts the light stick (sample 2, against it)
    assert opposing_torque_share(VEHICLE, throttle, yaw, armed, LIGHT_YAW_NORM) == 2 / 4


def test_steady_needs_a_full_window_of_still_sticks():
    t = np.arange(0.0, 1.0, 0.01)
    sticks = np.zeros((t.size, 4))
    sticks[t >= 0.5, 0] = 0.3  # a step at 0.5 s
    steady = steady_sticks(t, sticks)
    assert not steady[:30].any()            # not yet 0.3 s of history
    assert steady[35:50].all()              # still before the step
    assert not steady[50:79].any()          # the step is within the last 0.3 s
    assert steady[81:].all()


def test_idle_while_steady_compares_with_manual_on_calm_steady_samples_only():
    t = np.arange(0.0, 2.0, 0.01)
    n = t.size
    sticks = np.zeros((n, 4))
    rates = np.zeros((n, 3))
    rates[150:, 1] = 0.2  # swinging: not calm
    manual = np.zeros((n, 6))
    throttle = manual.copy()
    throttle[100:125, 0] = 0.1  # acts on a quarter of... the calm steady part 30..149
    share, count = idle_while_steady_share(t, sticks, rates, np.ones(n, dtype=bool), throttle,
                                           manual)
    assert count == 150 - 30
    assert share == (count - 25) / count
