"""The model is exactly physics.md's equations: a plain numpy transcription agrees with the fast
path, M is symmetric positive definite, and energy is conserved with dissipation off (item 7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DT_S

from lab.physics.scenarios import simulate
from services.common.vehicle import VehicleParams, allocation_matrix
from services.driver.physics.kinematics import (
    euler_from_quaternion,
    quaternion_from_euler,
    rotation_matrix,
    skew,
)
from services.driver.physics.model import BlimpModel, mass_matrix
from services.driver.physics.state import BlimpState


def reference_nu_dot(p: VehicleParams, s: BlimpState, extra: np.ndarray) -> np.ndarray:
    """physics.md, line by line, with no attention to speed."""
    m, g = p.mass_kg, p.g_m_s2
    r_g = np.array([0.0, 0.0, p.r1_m])
    S = skew(r_g)
    m_rb = np.zeros((6, 6))
    m_rb[:3, :3] = m * np.eye(3)
    m_rb[:3, 3:] = -m * S
    m_rb[3:, :3] = m * S
    m_rb[3:, 3:] = np.diag(p.inertia_cg_kg_m2) - m * S @ S
    M = m_rb + np.diag([*p.added_mass_kg, 0, 0, 0])
    v, w = s.v_m_s, s.w_rad_s
    h = M @ s.nu
    C = np.concatenate([np.cross(w, h[:3]), np.cross(w, h[3:]) + np.cross(v, h[:3])])
    R = rotation_matrix(s.q)
    B = m * g + p.buoyancy_trim_n
    W = R.T @ np.array([0, 0, m * g])
    B_b = R.T @ np.array([0, 0, -B])
    g_q = np.concatenate([W + B_b, np.cross(r_g, W)])
    dv = np.array(p.linear_drag_n_s_m)
    dq = np.array(p.quadratic_drag_n_s2_m2)
    dw = np.array(p.rotational_drag_n_m_s) + np.array([0, 0, dv[0] * p.r3_m**2])
    D = np.concatenate([dv * v + dq * np.abs(v) * v, dw * w])
    v_world = R @ v
    descent = np.concatenate([R.T @ np.array([0, 0, p.descent_coeff_n_s2_m2 * (
        v_world[0] ** 2 + v_world[1] ** 2)]), np.zeros(3)])
    tau_thrust = allocation_matrix(p) @ s.thrust_n
    return np.linalg.solve(M, tau_thrust + g_q + descent + extra - C - D)


def _random_states(n: int, seed: int) -> list[BlimpState]:
    rng = np.random.default_rng(seed)
    return [
        BlimpState.from_euler(*rng.uniform(-0.5, 0.5, 3), p_m=rng.normal(0, 1, 3),
                              v_m_s=rng.uniform(-0.6, 0.6, 3), w_rad_s=rng.uniform(-1, 1, 3),
                              thrust_n=rng.uniform(0.0, 0.04, 6))
        for _ in range(n)
    ]


@pytest.mark.parametrize("trim_n", [0.0, 0.003])
def test_fast_derivative_equals_a_plain_transcription_of_the_spec(
    params: VehicleParams, trim_n: float
) -> None:
    p = params.model_copy(update={"buoyancy_trim_n": trim_n})
    model = BlimpModel(p)
    rng = np.random.default_rng(7)
    for s in _random_states(20, seed=3):
        extra = rng.normal(0.0, 0.01, 6)
        expected = reference_nu_dot(p, s, extra)
        assert model.nu_dot(s, extra) == pytest.approx(expected, rel=1e-12, abs=1e-14)
        d = model.derivative(s, extra)
        assert d[:3] == pytest.approx(rotation_matrix(s.q) @ s.v_m_s, abs=1e-15)


def test_mass_matrix_is_symmetric_positive_definite_with_cg_coupling(params: VehicleParams) -> None:
    M = mass_matrix(params)
    assert np.array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    m_r1 = params.mass_kg * params.r1_m
    assert M[0, 4] == pytest.approx(m_r1) and M[1, 3] == pytest.approx(-m_r1)
    assert M[3, 3] == pytest.approx(params.inertia_cg_kg_m2[0] + params.mass_kg * params.r1_m**2)


def test_pendulum_restoring_moment_is_minus_m_g_r1_sin_theta(params: VehicleParams) -> None:
    # At rest C and D vanish, so M nu_dot is the restoring wrench g(q) alone.
    model = BlimpModel(params)
    theta = math.radians(10.0)
    wrench = model.mass_matrix @ model.nu_dot(BlimpState.from_euler(pitch_rad=theta))
    m_g = params.mass_kg * params.g_m_s2
    assert wrench[4] == pytest.approx(-m_g * params.r1_m * math.sin(theta))
    # weight and buoyancy cancel as forces at neutral buoyancy
    assert wrench[[0, 1, 2, 3, 5]] == pytest.approx(np.zeros(5), abs=1e-15)


def test_energy_is_conserved_with_dissipation_and_thrust_off(
    params_conservative: VehicleParams,
) -> None:
    # Given a tumbling, drifting, swinging blimp with every dissipative term off
    model = BlimpModel(params_conservative)
    start = BlimpState.from_euler(0.1, 0.2, 0.3, v_m_s=(0.2, -0.1, 0.05), w_rad_s=(0.3, -0.2, 0.5))
    # When it is integrated for 60 s at dt = 5 ms
    traj = simulate(model, start, 60.0, DT_S)
    energy = np.array([model.energy_j(traj.state(k)) for k in range(0, len(traj.t_s), 20)])
    # Then 1/2 nu^T M nu + potential (gravity at the CG, buoyancy at the CB) stays within 1e-6,
    # relative to the energy above the resting equilibrium (harder than relative to |E|).
    rest_j = model.energy_j(BlimpState.make())
    drift = np.abs(energy - energy[0]).max()
    assert drift / (energy[0] - rest_j) < 1e-6
    assert drift / abs(energy[0]) < 1e-6


def test_quaternion_stays_unit(params: VehicleParams) -> None:
    start = BlimpState.from_euler(0.3, -0.2, 1.0, w_rad_s=(0.5, -0.4, 1.5))
    traj = simulate(BlimpModel(params), start, 5.0, DT_S)
    assert np.linalg.norm(traj.q, axis=1) == pytest.approx(np.ones(len(traj.t_s)), abs=1e-14)


@pytest.mark.parametrize("euler", [(0.1, 0.2, 0.3), (-0.5, 1.2, -3.0), (0.0, 0.0, 3.1)])
def test_euler_quaternion_round_trip(euler: tuple[float, float, float]) -> None:
    q = quaternion_from_euler(*euler)
    assert euler_from_quaternion(q) == pytest.approx(euler, abs=1e-12)
    assert BlimpState.make(q=q).euler_rad == pytest.approx(euler, abs=1e-12)
    rot = rotation_matrix(q)
    assert rot @ rot.T == pytest.approx(np.eye(3), abs=1e-14)
    # ZYX: R = Rz(yaw) Ry(pitch) Rx(roll)
    cr, sr = math.cos(euler[0]), math.sin(euler[0])
    cp, sp = math.cos(euler[1]), math.sin(euler[1])
    cy, sy = math.cos(euler[2]), math.sin(euler[2])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    assert rot == pytest.approx(rz @ ry @ rx, abs=1e-14)


def test_world_velocity_accessor(params: VehicleParams) -> None:
    s = BlimpState.from_euler(yaw_rad=math.pi / 2, v_m_s=(1.0, 0.0, 0.0))
    assert s.v_world_m_s == pytest.approx((0.0, 1.0, 0.0), abs=1e-15)  # nose east: moving east


def test_state_is_immutable_and_validated() -> None:
    s = BlimpState.make()
    with pytest.raises(ValueError):
        s.x[0] = 1.0
    with pytest.raises(ValueError, match="shape"):
        BlimpState(np.zeros(5))
