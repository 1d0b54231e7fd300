"""Open-loop experiments from physics.md's acceptance list, shared by tests, plots and bench."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from services.common.vehicle import N_MOTORS, VehicleParams
from services.driver.physics.kinematics import euler_from_quaternion
from services.driver.physics.model import (
    BlimpModel,
    wrench_at_point,
)
from services.driver.physics.state import (
    NU_SLICE,
    P_SLICE,
    Q_SLICE,
    THRUST_SLICE,
    V_SLICE,
    W_SLICE,
    BlimpState,
)


@dataclass(frozen=True)
class Trajectory:
    """Sampled states: t_s (K,), x (K, 19) in the BlimpState layout."""

    t_s: np.ndarray
    x: np.ndarray

    @property
    def p_m(self) -> np.ndarray:
        return self.x[:, P_SLICE]

    @property
    def q(self) -> np.ndarray:
        return self.x[:, Q_SLICE]

    @property
    def v_m_s(self) -> np.ndarray:
        return self.x[:, V_SLICE]

    @property
    def w_rad_s(self) -> np.ndarray:
        return self.x[:, W_SLICE]

    @property
    def nu(self) -> np.ndarray:
        return self.x[:, NU_SLICE]

    @property
    def thrust_n(self) -> np.ndarray:
        return self.x[:, THRUST_SLICE]

    @property
    def euler_rad(self) -> np.ndarray:
        """(K, 3) roll, pitch, yaw."""
        return euler_from_quaternion(self.q)

    def state(self, k: int) -> BlimpState:
        return BlimpState(self.x[k])


def simulate(
    model: BlimpModel,
    state0: BlimpState,
    duration_s: float,
    dt_s: float,
    motor_command_norm: ArrayLike | None = None,
    extra_body_wrench: ArrayLike | None = None,
) -> Trajectory:
    """Step with constant inputs for duration_s; the trajectory includes the initial state."""
    n_steps = round(duration_s / dt_s)
    cmd = np.zeros(N_MOTORS) if motor_command_norm is None else np.asarray(motor_command_norm)
    xs = np.empty((n_steps + 1, state0.x.size))
    xs[0] = state0.x
    s = state0
    for k in range(1, n_steps + 1):
        s = model.step(s, cmd, dt_s, extra_body_wrench)
        xs[k] = s.x
    return Trajectory(np.arange(n_steps + 1) * dt_s, xs)


def forward_force_command_norm(params: VehicleParams, force_n: float) -> np.ndarray:
    """Commands for motors 0 and 1 (front pair) that together push forward with force_n."""
    # Each front motor points 45 degrees off the x axis; their sideways components cancel.
    per_motor_n = force_n / (2.0 * math.cos(math.pi / 4))
    if not 0.0 <= per_motor_n <= params.tmax_h_n:
        raise ValueError(f"forward force {force_n} N is outside what the front pair can give")
    cmd = np.zeros(N_MOTORS)
    cmd[0] = cmd[1] = per_motor_n / params.tmax_h_n
    return cmd


def thruster_plane_wrench(params: VehicleParams, force_body_n: ArrayLike) -> np.ndarray:
    """Wrench of a force applied on the z axis at the thruster plane (0, 0, r2)."""
    return wrench_at_point(force_body_n, (0.0, 0.0, params.r2_m))


def predicted_trim_pitch_rad(params: VehicleParams, force_n: float) -> float:
    """theta0 with sin(theta0) = F r2 / (m g r1): the paper's steady nose-up angle."""
    return math.asin(force_n * params.r2_m / (params.mass_kg * params.g_m_s2 * params.r1_m))


def free_swing(
    model: BlimpModel, pitch0_rad: float = math.radians(10.0), duration_s: float = 20.0,
    dt_s: float = 0.005,
) -> Trajectory:
    """Pitched by pitch0_rad and released from rest with no thrust."""
    return simulate(model, BlimpState.from_euler(pitch_rad=pitch0_rad), duration_s, dt_s)


def forward_step(
    model: BlimpModel, force_n: float = 0.02, duration_s: float = 20.0, dt_s: float = 0.005
) -> Trajectory:
    """From rest, the front motor pair commanded to push forward with force_n (after the lag)."""
    cmd = forward_force_command_norm(model.params, force_n)
    return simulate(model, BlimpState.make(), duration_s, dt_s, motor_command_norm=cmd)


def _refine_extremum(t_s: np.ndarray, y: np.ndarray, k: int) -> tuple[float, float]:
    """Vertex of the parabola through samples k-1, k, k+1: sub-sample peak time and value."""
    y0, y1, y2 = y[k - 1], y[k], y[k + 1]
    denom = y0 - 2.0 * y1 + y2
    off = 0.0 if denom == 0.0 else 0.5 * (y0 - y2) / denom
    dt = t_s[1] - t_s[0]
    return float(t_s[k] + off * dt), float(y1 - 0.25 * (y0 - y2) * off)


def oscillation_metrics(
    t_s: np.ndarray, signal: np.ndarray, equilibrium: float = 0.0
) -> tuple[float, float]:
    """(frequency Hz, damping ratio) of a decaying oscillation about `equilibrium`.

    Uses the maxima and minima: frequency from their mean spacing, damping from a straight-line
    fit of log |peak - equilibrium| against time (sigma), zeta = sigma / sqrt(sigma^2 + omega_d^2).
    """
    y = np.asarray(signal, dtype=float) - equilibrium
    inner = y[1:-1]
    is_max = (inner > y[:-2]) & (inner >= y[2:])
    is_min = (inner < y[:-2]) & (inner <= y[2:])
    idx = np.flatnonzero(is_max | is_min) + 1
    if idx.size < 4:
        raise ValueError("fewer than four extrema: not an oscillation")
    peaks = [_refine_extremum(t_s, y, int(k)) for k in idx]
    t_pk = np.array([p[0] for p in peaks])
    a_pk = np.abs(np.array([p[1] for p in peaks]))
    half_period_s = float(np.mean(np.diff(t_pk)))
    omega_d = math.pi / half_period_s
    sigma = -float(np.polyfit(t_pk, np.log(a_pk), 1)[0])
    return omega_d / (2.0 * math.pi), sigma / math.hypot(sigma, omega_d)
