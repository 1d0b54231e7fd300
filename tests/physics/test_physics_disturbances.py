"""Disturbances: off by default, seeded, and each pushes the blimp the way it should."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DT_S
from pydantic import ValidationError

from lab.physics.scenarios import simulate
from services.common.vehicle import VehicleParams
from services.driver.physics.disturbances import DisturbanceParams, DisturbanceProcess
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState


def test_defaults_are_off() -> None:
    d = DisturbanceParams()
    assert not d.active
    assert DisturbanceParams(gust_sigma_n=0.001).active
    process = DisturbanceProcess(d)
    process.advance(100.0)
    assert process.buoyancy_delta_n == 0.0 and process.thrust_scale == 1.0
    assert np.array_equal(process.gust_world_n, np.zeros((1, 2)))


@pytest.mark.parametrize(
    "bad", [{"thrust_scale": 1.5}, {"helium_loss_n_s": -1.0}, {"gust_tau_s": 0.0}, {"wind": 1.0}]
)
def test_invalid_disturbances_are_rejected(bad: dict[str, float]) -> None:
    with pytest.raises(ValidationError):
        DisturbanceParams(**bad)  # type: ignore[arg-type]


def test_extra_buoyancy_climbs_at_the_drag_limited_rate(params: VehicleParams) -> None:
    lift_n = 0.001
    model = BlimpModel(params, DisturbanceParams(buoyancy_offset_n=lift_n))
    traj = simulate(model, BlimpState.make(), 30.0, DT_S)
    dl, dq = params.linear_drag_n_s_m[2], params.quadratic_drag_n_s2_m2[2]
    v_up = (-dl + math.sqrt(dl * dl + 4 * dq * lift_n)) / (2 * dq)
    assert -traj.v_m_s[-1, 2] == pytest.approx(v_up, rel=0.01)
    assert np.abs(traj.euler_rad[:, :2]).max() < 1e-12  # lift at the CB does not tilt


def test_buoyancy_trim_from_vehicle_params_acts_like_an_offset(params: VehicleParams) -> None:
    heavy = params.model_copy(update={"buoyancy_trim_n": -0.001})
    traj = simulate(BlimpModel(heavy), BlimpState.make(), 10.0, DT_S)
    assert traj.p_m[-1, 2] > 0.05  # sinks


def test_helium_loss_makes_it_sink_ever_faster(params: VehicleParams) -> None:
    model = BlimpModel(params, DisturbanceParams(helium_loss_n_s=1e-4))
    traj = simulate(model, BlimpState.make(), 20.0, DT_S)
    assert model.disturbance.buoyancy_delta_n == pytest.approx(-2e-3)
    vz = traj.v_m_s[:, 2]
    assert vz[-1] > vz[len(vz) // 2] > 0.0


def test_gust_process_statistics_and_seed() -> None:
    gusts = DisturbanceParams(gust_sigma_n=0.002, gust_tau_s=2.0)

    def run(seed: int) -> np.ndarray:
        process = DisturbanceProcess(gusts, seed=seed)
        out = np.empty((20000, 2))
        for k in range(len(out)):
            process.advance(0.05)
            out[k] = process.gust_world_n[0]
        return out

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a[1000:].std(axis=0) == pytest.approx([0.002, 0.002], rel=0.2)
    lag = round(2.0 / 0.05)  # one correlation time: autocorrelation 1/e
    x = a[1000:, 0] - a[1000:, 0].mean()
    assert np.dot(x[:-lag], x[lag:]) / np.dot(x, x) == pytest.approx(math.exp(-1), abs=0.12)


def test_gusts_push_the_blimp_around(params: VehicleParams) -> None:
    model = BlimpModel(params, DisturbanceParams(gust_sigma_n=0.003, gust_tau_s=2.0), seed=9)
    traj = simulate(model, BlimpState.make(), 20.0, DT_S)
    assert np.hypot(traj.p_m[-1, 0], traj.p_m[-1, 1]) > 0.05
