"""The batch model integrates the same equations as the single model, vehicle by vehicle."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DT_S

from lab.physics.batch import BatchBlimpModel, stack_states, unstack_states
from services.common.vehicle import VehicleParams
from services.driver.physics.disturbances import DisturbanceParams
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState


def _scenario(n: int, seed: int) -> tuple[list[BlimpState], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    states = [
        BlimpState.from_euler(*rng.uniform(-0.4, 0.4, 3), p_m=rng.normal(0, 1, 3),
                              v_m_s=rng.uniform(-0.4, 0.4, 3), w_rad_s=rng.uniform(-0.8, 0.8, 3),
                              thrust_n=rng.uniform(0.0, 0.03, 6))
        for _ in range(n)
    ]
    commands = np.clip(rng.uniform(-0.3, 1.2, (n, 6)), -1.0, 1.0)
    extra = rng.normal(0.0, 0.004, (n, 6))
    return states, commands, extra


@pytest.mark.parametrize(
    "disturbances",
    [None, DisturbanceParams(buoyancy_offset_n=0.002, helium_loss_n_s=1e-4, thrust_scale=0.8)],
)
def test_batch_matches_single_model_trajectories(
    params: VehicleParams, disturbances: DisturbanceParams | None
) -> None:
    # Given 6 different vehicles, commands and extra wrenches
    states, commands, extra = _scenario(6, seed=11)
    singles = [BlimpModel(params, disturbances) for _ in states]
    batch = BatchBlimpModel(params, n=len(states), disturbances=disturbances)
    x = stack_states(states)
    # When both are stepped for 3 s, with the command changing half way
    for k in range(round(3.0 / DT_S)):
        cmd = commands if k < 300 else commands[::-1]
        x = batch.step(x, cmd, DT_S, extra)
        states = [m.step(s, c, DT_S, e) for m, s, c, e in zip(singles, states, cmd, extra,
                                                             strict=True)]
    # Then the trajectories agree to rounding
    assert np.abs(x - stack_states(states)).max() < 1e-9
    nu_dot_single = np.array([m.nu_dot(s, e) for m, s, e in zip(singles, states, extra,
                                                                 strict=True)])
    assert np.abs(batch.nu_dot(x, extra) - nu_dot_single).max() < 1e-9


def test_batch_broadcasts_one_extra_wrench(params: VehicleParams) -> None:
    states, commands, _ = _scenario(3, seed=2)
    wrench = np.array([0.01, 0.0, 0.0, 0.0, 0.0026, 0.0])
    batch = BatchBlimpModel(params, n=3)
    x = batch.step(stack_states(states), commands, DT_S, wrench)
    single = BlimpModel(params)
    expected = [single.step(s, c, DT_S, wrench) for s, c in zip(states, commands, strict=True)]
    assert np.abs(x - stack_states(expected)).max() < 1e-12
    assert [s.x.tolist() for s in unstack_states(x)] == x.tolist()


def test_batch_rejects_wrong_shapes(params: VehicleParams) -> None:
    batch = BatchBlimpModel(params, n=2)
    x = np.tile(BlimpState.make().x, (2, 1))
    with pytest.raises(ValueError, match="shape"):
        batch.step(x, np.zeros((3, 6)), DT_S)
    with pytest.raises(ValueError, match="shape"):
        batch.step(x[:1], np.zeros((2, 6)), DT_S)


def test_batch_gusts_are_per_vehicle_and_seeded(params: VehicleParams) -> None:
    gusty = DisturbanceParams(gust_sigma_n=0.003, gust_tau_s=1.0)
    runs = []
    for seed in (5, 5, 6):
        batch = BatchBlimpModel(params, n=2, disturbances=gusty, seed=seed)
        x = np.tile(BlimpState.make().x, (2, 1))
        for _ in range(400):
            x = batch.step(x, np.zeros((2, 6)), DT_S)
        runs.append(x)
    assert np.array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])
    assert not np.allclose(runs[0][0], runs[0][1])  # the two vehicles see different gusts
