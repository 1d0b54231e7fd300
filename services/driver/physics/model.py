"""Rigid-body 6-DOF blimp dynamics in Kirchhoff/Fossen form about the CB, integrated with RK4.

Equations (physics.md): p_dot = R v, q_dot = q x [0, w] / 2,
M nu_dot = tau_thrust + g(q) + tau_descent + tau_disturbance - C(nu) - D(nu), with
M = M_RB + M_A about the CB and the CG at r_g = (0, 0, r1), C(nu) = [w x h_l; w x h_a + v x h_l]
from h = M nu, g(q) = [W + B_b; r_g x W], D(nu) = [Dv v + Dq |v| v; Dw w] with the yaw drag
Dwz + Dvx r3^2, and the descent force k_B v_h^2 world-down at the CB.

The hot path (`step`) is written in plain Python floats: for one 19-element state that is several
times faster than numpy, whose per-call overhead would dominate. `batch.py` implements the same
equations with numpy for many vehicles at once, and the tests check that the two agree. The
state vector and `BlimpState` are `state.py`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from services.common.vehicle import (
    N_MOTORS,
    VehicleParams,
    allocation_matrix,
    command_to_thrust_n,
    thrust_limits_n,
)
from services.driver.physics.disturbances import DisturbanceParams, DisturbanceProcess
from services.driver.physics.kinematics import skew
from services.driver.physics.state import (
    NU_SLICE,
    P_SLICE,
    Q_SLICE,
    RIGID_SIZE,
    STATE_SIZE,
    THRUST_SLICE,
    V_SLICE,
    W_SLICE,
    BlimpState,
)

__all__ = [  # the state's layout lives in state.py; found here too
    "NU_SLICE", "P_SLICE", "Q_SLICE", "RIGID_SIZE", "STATE_SIZE", "THRUST_SLICE", "V_SLICE",
    "W_SLICE", "BlimpModel", "BlimpState", "cg_offset_m", "mass_matrix",
    "rotational_drag_eff_n_m_s", "wrench_at_point",
]

def wrench_at_point(force_body_n: ArrayLike, point_body_m: ArrayLike) -> np.ndarray:
    """(6,) body wrench about the CB of a force (body axes) applied at a body point."""
    f = np.asarray(force_body_n, dtype=float)
    r = np.asarray(point_body_m, dtype=float)
    return np.concatenate([f, np.cross(r, f)])


def cg_offset_m(params: VehicleParams) -> np.ndarray:
    """r_g: CG position in body axes relative to the CB."""
    return np.array([0.0, 0.0, params.r1_m])


def mass_matrix(params: VehicleParams) -> np.ndarray:
    """M = M_RB + M_A (6, 6) about the CB, straight from the physics.md formula."""
    m = params.mass_kg
    s = skew(cg_offset_m(params))
    i_g = np.diag(params.inertia_cg_kg_m2)
    m_rb = np.block([[m * np.eye(3), -m * s], [m * s, i_g - m * s @ s]])
    m_a = np.diag([*params.added_mass_kg, 0.0, 0.0, 0.0])
    return np.asarray(m_rb + m_a)


def rotational_drag_eff_n_m_s(params: VehicleParams) -> np.ndarray:
    """Dw with the paper's yaw term: Dwz_eff = Dwz + Dvx r3^2 (drag of the thruster ring)."""
    dw = np.array(params.rotational_drag_n_m_s, dtype=float)
    dw[2] += params.linear_drag_n_s_m[0] * params.r3_m**2
    return dw


# Entries of M (and M^-1) that may be non-zero when r_g lies on the body z axis and the inertia
# and added mass are diagonal: surge couples to pitch, sway to roll, heave and yaw stand alone.
_MASS_PATTERN = np.eye(6, dtype=bool)
for _i, _j in ((0, 4), (4, 0), (1, 3), (3, 1)):
    _MASS_PATTERN[_i, _j] = True


_ZERO6 = [0.0] * 6


def _lag_factors(dt_s: float, tau_s: float) -> tuple[float, float]:
    """exp(-h/tau) at the RK4 half step and full step: the exact solution of the motor lag."""
    return math.exp(-0.5 * dt_s / tau_s), math.exp(-dt_s / tau_s)


Rhs = Callable[
    [list[float], list[float], list[float], float, float, float, float], tuple[float, ...]
]


def _make_rhs(params: VehicleParams, m_full: np.ndarray, m_inv: np.ndarray) -> Rhs:
    """The right-hand side as a closure over plain floats.

    Closure variables are the fastest loads CPython has; pydantic or numpy access in here would
    cost more than the arithmetic.
    """
    f = float
    m11, m22, m33 = f(m_full[0, 0]), f(m_full[1, 1]), f(m_full[2, 2])
    c04, c13 = f(m_full[0, 4]), f(m_full[1, 3])
    j1, j2, j3 = f(m_full[3, 3]), f(m_full[4, 4]), f(m_full[5, 5])
    i00, i04, i40, i44 = f(m_inv[0, 0]), f(m_inv[0, 4]), f(m_inv[4, 0]), f(m_inv[4, 4])
    i11, i13, i31, i33 = f(m_inv[1, 1]), f(m_inv[1, 3]), f(m_inv[3, 1]), f(m_inv[3, 3])
    i22, i55 = f(m_inv[2, 2]), f(m_inv[5, 5])
    dvx, dvy, dvz = map(f, params.linear_drag_n_s_m)
    dqx, dqy, dqz = map(f, params.quadratic_drag_n_s2_m2)
    dwx, dwy, dwz = map(f, rotational_drag_eff_n_m_s(params))
    mg_r1 = params.mass_kg * params.g_m_s2 * params.r1_m
    k_b = f(params.descent_coeff_n_s2_m2)

    def rhs(
        y: list[float],
        wt: list[float],
        wd: list[float],
        e: float,
        f_net: float,
        gn: float,
        ge: float,
    ) -> tuple[float, ...]:
        """d/dt of the rigid part (p, q, nu).

        Applied body wrench (thrust + extra) is wt + e * wd: the motor-lag solution at this stage's
        time. f_net is weight minus buoyancy, (gn, ge) the world gust force.
        """
        qw, qx, qy, qz, vx, vy, vz, wx, wy, wz = y[3:13]

        # R(q), homogeneous form (see kinematics.rotation_matrix).
        ww, xx, yy, zz = qw * qw, qx * qx, qy * qy, qz * qz
        s = 1.0 / (ww + xx + yy + zz)
        s2 = 2.0 * s
        xy, xz, yz, wx_, wy_, wz_ = qx * qy, qx * qz, qy * qz, qw * qx, qw * qy, qw * qz
        r00, r01, r02 = (ww + xx - yy - zz) * s, (xy - wz_) * s2, (xz + wy_) * s2
        r10, r11, r12 = (xy + wz_) * s2, (ww - xx + yy - zz) * s, (yz - wx_) * s2
        r20, r21, r22 = (xz - wy_) * s2, (yz + wx_) * s2, (ww - xx - yy + zz) * s

        pdx = r00 * vx + r01 * vy + r02 * vz
        pdy = r10 * vx + r11 * vy + r12 * vz
        pdz = r20 * vx + r21 * vy + r22 * vz

        # Generalised momentum h = M nu (only the non-zero entries of M).
        hlx = m11 * vx + c04 * wy
        hly = m22 * vy + c13 * wx
        hlz = m33 * vz
        hax = j1 * wx + c13 * vy
        hay = j2 * wy + c04 * vx
        haz = j3 * wz

        # Weight minus buoyancy and the descent force both point world-down: R^T e3 = row 2 of R.
        f_down = f_net + k_b * (pdx * pdx + pdy * pdy)

        fx = (wt[0] + e * wd[0] + f_down * r20 + r00 * gn + r10 * ge - (wy * hlz - wz * hly)
              - (dvx + dqx * abs(vx)) * vx)
        fy = (wt[1] + e * wd[1] + f_down * r21 + r01 * gn + r11 * ge - (wz * hlx - wx * hlz)
              - (dvy + dqy * abs(vy)) * vy)
        fz = (wt[2] + e * wd[2] + f_down * r22 + r02 * gn + r12 * ge - (wx * hly - wy * hlx)
              - (dvz + dqz * abs(vz)) * vz)
        # r_g x W with r_g = (0, 0, r1) and W = m g R^T e3.
        mx = (wt[3] + e * wd[3] - mg_r1 * r21 - (wy * haz - wz * hay + vy * hlz - vz * hly)
              - dwx * wx)
        my = (wt[4] + e * wd[4] + mg_r1 * r20 - (wz * hax - wx * haz + vz * hlx - vx * hlz)
              - dwy * wy)
        mz = wt[5] + e * wd[5] - (wx * hay - wy * hax + vx * hly - vy * hlx) - dwz * wz

        return (
            pdx, pdy, pdz,
            -0.5 * (qx * wx + qy * wy + qz * wz),
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy + qz * wx - qx * wz),
            0.5 * (qw * wz + qx * wy - qy * wx),
            i00 * fx + i04 * my,
            i11 * fy + i13 * mx,
            i22 * fz,
            i31 * fy + i33 * mx,
            i40 * fx + i44 * my,
            i55 * mz,
        )  # fmt: skip

    return rhs


class BlimpModel:
    """One blimp: `step` advances a BlimpState by dt with RK4 under normalised motor commands.

    The motor lag is linear, so it is integrated exactly (thrust at each RK4 stage time comes from
    the exponential solution) rather than approximated by the RK4 stages.
    """

    def __init__(
        self,
        params: VehicleParams | None = None,
        disturbances: DisturbanceParams | None = None,
        seed: int = 0,
    ) -> None:
        p = params if params is not None else VehicleParams()
        self.params = p
        self.disturbance = DisturbanceProcess(disturbances, seed=seed, n=1)

        m_full = mass_matrix(p)
        if np.any(m_full[~_MASS_PATTERN] != 0.0):
            raise ValueError("mass matrix has couplings the fast path does not implement")
        m_inv = np.linalg.inv(m_full)
        self.mass_matrix = m_full
        self.mass_matrix_inv = m_inv
        self.allocation = allocation_matrix(p)
        self.thrust_lo_n, self.thrust_hi_n = thrust_limits_n(p)

        self._rhs = _make_rhs(p, m_full, m_inv)
        self._mg_n = p.mass_kg * p.g_m_s2
        self._tau_m_s = p.motor_lag_s
        self._lag_cache: tuple[float, float, float] = (-1.0, 0.0, 0.0)
        self._lo: list[float] = self.thrust_lo_n.tolist()
        self._hi: list[float] = self.thrust_hi_n.tolist()
        self._target_cache: tuple[list[float], float, list[float], list[float]] | None = None

    # -- forces ---------------------------------------------------------------------------------

    def buoyancy_n(self) -> float:
        """B now: weight + dB_trim + disturbance buoyancy change, N."""
        return self._mg_n + self.params.buoyancy_trim_n + self.disturbance.buoyancy_delta_n

    def target_thrust_n(self, motor_command_norm: ArrayLike) -> np.ndarray:
        """Thrust each motor is heading for: saturated command times the battery-sag factor."""
        cmd = np.asarray(motor_command_norm, dtype=float)
        if cmd.shape != (N_MOTORS,):
            raise ValueError(f"motor_command_norm must have shape ({N_MOTORS},), got {cmd.shape}")
        return command_to_thrust_n(self.params, cmd) * self.disturbance.thrust_scale

    def _target(self, motor_command_norm: ArrayLike) -> tuple[list[float], list[float]]:
        """(target thrust, its wrench A @ target) as lists, cached on the command value.

        The driver repeats a command over several physics steps, and the conversion (numpy plus
        pydantic access) costs about as much as a whole RK4 step.
        """
        key: list[float] = np.asarray(motor_command_norm, dtype=float).tolist()
        cached = self._target_cache
        if cached is not None and cached[0] == key and cached[1] == self.disturbance.thrust_scale:
            return cached[2], cached[3]
        target = self.target_thrust_n(key)
        result = (target.tolist(), (self.allocation @ target).tolist())
        self._target_cache = (key, self.disturbance.thrust_scale, *result)
        return result

    def _held_inputs(self) -> tuple[float, float, float]:
        """Disturbance inputs held over one step: (weight - buoyancy, gust north, gust east)."""
        f_net = self._mg_n - self.buoyancy_n()
        gust = self.disturbance.gust_world_n[0]
        return f_net, float(gust[0]), float(gust[1])

    # -- public API -----------------------------------------------------------------------------

    def step(
        self,
        state: BlimpState,
        motor_command_norm: ArrayLike,
        dt_s: float,
        extra_body_wrench: ArrayLike | None = None,
    ) -> BlimpState:
        """Advance by dt_s. extra_body_wrench (6,) [F; M] body axes about the CB is held over the
        step (tests use it to apply pure forces; wrench_at_point builds one)."""
        x = state.x.tolist()
        target, w_target = self._target(motor_command_norm)
        # Saturate the incoming thrust too (a hand-built state may be outside the limits); the
        # lag then keeps every stage between two in-range values, so one-way props never go
        # negative.
        dthrust = [min(max(a, lo), hi) - b
                   for a, b, lo, hi in zip(x[13:], target, self._lo, self._hi, strict=True)]
        w_decay = (self.allocation @ dthrust).tolist()
        if extra_body_wrench is not None:
            extra = np.asarray(extra_body_wrench, dtype=float).tolist()
            w_target = [a + b for a, b in zip(w_target, extra, strict=True)]

        cached_dt, e_half, e_full = self._lag_cache
        if dt_s != cached_dt:
            e_half, e_full = _lag_factors(dt_s, self._tau_m_s)
            self._lag_cache = (dt_s, e_half, e_full)

        f_net, gn, ge = self._held_inputs()
        rhs = self._rhs
        hh = 0.5 * dt_s
        y0 = x[:RIGID_SIZE]
        k1 = rhs(y0, w_target, w_decay, 1.0, f_net, gn, ge)
        y = [a + hh * b for a, b in zip(y0, k1, strict=True)]
        k2 = rhs(y, w_target, w_decay, e_half, f_net, gn, ge)
        y = [a + hh * b for a, b in zip(y0, k2, strict=True)]
        k3 = rhs(y, w_target, w_decay, e_half, f_net, gn, ge)
        y = [a + dt_s * b for a, b in zip(y0, k3, strict=True)]
        k4 = rhs(y, w_target, w_decay, e_full, f_net, gn, ge)
        h6 = dt_s / 6.0
        y1 = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
              for a, b1, b2, b3, b4 in zip(y0, k1, k2, k3, k4, strict=True)]
        qn = 1.0 / math.sqrt(y1[3] * y1[3] + y1[4] * y1[4] + y1[5] * y1[5] + y1[6] * y1[6])
        y1[3] *= qn
        y1[4] *= qn
        y1[5] *= qn
        y1[6] *= qn

        thrust = [a + e_full * d for a, d in zip(target, dthrust, strict=True)]
        out = np.array(y1 + thrust)
        self.disturbance.advance(dt_s)
        return BlimpState.adopt(out)

    def derivative(
        self, state: BlimpState, extra_body_wrench: ArrayLike | None = None
    ) -> np.ndarray:
        """(13,) d/dt of (p, q, nu) at `state`, with the state's actual thrust."""
        wrench = self.allocation @ state.thrust_n
        if extra_body_wrench is not None:
            wrench = wrench + np.asarray(extra_body_wrench, dtype=float)
        f_net, gn, ge = self._held_inputs()
        return np.array(self._rhs(state.x[:RIGID_SIZE].tolist(), wrench.tolist(), _ZERO6, 0.0,
                                  f_net, gn, ge))

    def nu_dot(self, state: BlimpState, extra_body_wrench: ArrayLike | None = None) -> np.ndarray:
        """(6,) body accelerations [v_dot; w_dot] at `state` (what the IMU model needs)."""
        return self.derivative(state, extra_body_wrench)[NU_SLICE]

    def kinetic_energy_j(self, state: BlimpState) -> float:
        """1/2 nu^T M nu, including the added-mass (air) kinetic energy."""
        nu = state.nu
        return 0.5 * float(nu @ self.mass_matrix @ nu)

    def potential_energy_j(self, state: BlimpState) -> float:
        """Gravity at the CG plus buoyancy at the CB, zero with both at world z = 0 (NED)."""
        z_cb = float(state.p_m[2])
        z_cg = z_cb + float((state.rotation @ cg_offset_m(self.params))[2])
        return -self._mg_n * z_cg + self.buoyancy_n() * z_cb

    def energy_j(self, state: BlimpState) -> float:
        """Total mechanical energy (conserved with damping, descent and thrust off)."""
        return self.kinetic_energy_j(state) + self.potential_energy_j(state)
