"""Motors: first-order lag tau_m toward the saturated command; one-way horizontal thrusters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DT_S

from services.common.vehicle import VehicleParams, command_to_thrust_n
from services.driver.physics.disturbances import DisturbanceParams
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState


def _run(model: BlimpModel, state: BlimpState, cmd: np.ndarray, steps: int) -> BlimpState:
    for _ in range(steps):
        state = model.step(state, cmd, DT_S)
    return state


def test_thrust_follows_a_step_with_time_constant_tau_m(params: VehicleParams) -> None:
    model = BlimpModel(params)
    cmd = np.array([1.0, 0.0, 0.0, 0.0, 1.0, -1.0])
    steps = round(params.motor_lag_s / DT_S)
    s = _run(model, BlimpState.make(), cmd, steps)
    target = command_to_thrust_n(params, cmd)
    # The lag is integrated exactly, so after tau_m the thrust is 1 - 1/e of the way there.
    assert s.thrust_n == pytest.approx(target * (1.0 - math.exp(-1.0)), rel=1e-12, abs=1e-15)
    s = _run(model, s, cmd, 20 * steps)
    assert s.thrust_n == pytest.approx(target, abs=1e-9)


def test_commands_saturate_at_the_thrust_limits(params: VehicleParams) -> None:
    model = BlimpModel(params)
    s = _run(model, BlimpState.make(), np.array([5.0, -3.0, 1.0, 0.5, 9.0, -9.0]), 400)
    expected = [params.tmax_h_n, 0.0, params.tmax_h_n, 0.5 * params.tmax_h_n,
                params.tmax_v_up_n, -params.tmax_v_dn_n]
    assert s.thrust_n == pytest.approx(expected, abs=1e-12)


def test_horizontal_thrusters_never_push_backwards(params: VehicleParams) -> None:
    # Even from a hand-built state with negative thrust and under random, out-of-range commands.
    model = BlimpModel(params)
    rng = np.random.default_rng(4)
    s = BlimpState.make(thrust_n=(-0.01, -0.02, 0.1, 0.0, -0.05, 0.05))
    lo = np.array([0.0] * 4 + [-params.tmax_v_dn_n] * 2)
    hi = np.array([params.tmax_h_n] * 4 + [params.tmax_v_up_n] * 2)
    for _ in range(500):
        s = model.step(s, rng.uniform(-2.0, 2.0, 6), DT_S)
        assert np.all(s.thrust_n >= lo) and np.all(s.thrust_n <= hi + 1e-15)


def test_forward_pair_pushes_forward_and_pitches_nose_up(params: VehicleParams) -> None:
    model = BlimpModel(params)
    t = params.tmax_h_n
    nu_dot = model.nu_dot(BlimpState.make(thrust_n=(t, t, 0.0, 0.0, 0.0, 0.0)))
    assert nu_dot[0] > 0 and nu_dot[4] > 0
    assert nu_dot[[1, 2, 3, 5]] == pytest.approx(np.zeros(4), abs=1e-12)


def test_vertical_pair_lifts(params: VehicleParams) -> None:
    model = BlimpModel(params)
    s = _run(model, BlimpState.make(), np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0]), 200)
    assert s.v_m_s[2] < 0.0 and s.p_m[2] < 0.0  # up is -z in NED


def test_battery_sag_scales_thrust(params: VehicleParams) -> None:
    model = BlimpModel(params, DisturbanceParams(thrust_scale=0.5))
    cmd = np.array([1.0, 0.2, 0.0, 0.0, 1.0, -1.0])
    s = _run(model, BlimpState.make(), cmd, 400)
    assert s.thrust_n == pytest.approx(0.5 * command_to_thrust_n(params, cmd), abs=1e-12)


def test_command_shape_is_checked(params: VehicleParams) -> None:
    with pytest.raises(ValueError, match="shape"):
        BlimpModel(params).step(BlimpState.make(), np.zeros(4), DT_S)


def test_changing_the_command_is_not_hidden_by_the_conversion_cache(
    params: VehicleParams,
) -> None:
    model = BlimpModel(params)
    cmd = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    s = model.step(BlimpState.make(), cmd, DT_S)
    cmd[0] = 0.0  # the caller reuses and mutates its array
    s = _run(model, s, cmd, 400)
    assert s.thrust_n[0] == pytest.approx(0.0, abs=1e-12)
