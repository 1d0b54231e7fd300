"""N blimps stepped together with numpy: the equations of model.py, vectorised over vehicles.

All quadratic terms (R(q) from q_i q_j, q_dot from q_i w_j, C(nu) from nu_a nu_c through
h = M nu) come from one matrix product over a table of pairwise products, so a derivative costs
about fifteen numpy calls whatever N is: per-call overhead, not arithmetic, bounds small batches.
States are (N, 19) arrays in the BlimpState layout; internally the code works on the
transpose, so that each state component is one contiguous row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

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
from services.driver.physics.model import (
    cg_offset_m,
    mass_matrix,
    rotational_drag_eff_n_m_s,
)
from services.driver.physics.state import (
    RIGID_SIZE,
    STATE_SIZE,
    BlimpState,
)


def _levi_civita() -> np.ndarray:
    eps = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[i, j, k], eps[i, k, j] = 1.0, -1.0
    return eps


def _coriolis_tensor() -> np.ndarray:
    """(6, 6, 6) Bc with C_i = sum Bc[i, a, b] nu_a h_b, i.e. C = [w x h_l; w x h_a + v x h_l]."""
    eps = _levi_civita()
    b = np.zeros((6, 6, 6))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                b[i, 3 + j, k] += eps[i, j, k]  # w x h_l
                b[3 + i, 3 + j, 3 + k] += eps[i, j, k]  # w x h_a
                b[3 + i, j, k] += eps[i, j, k]  # v x h_l
    return b


def _rotation_terms() -> list[dict[tuple[int, int], float]]:
    """Homogeneous R entries (row-major) and |q|^2 as sums of c q_i q_j, q = (w, x, y, z)."""
    w, x, y, z = 0, 1, 2, 3
    return [
        {(w, w): 1, (x, x): 1, (y, y): -1, (z, z): -1},
        {(x, y): 2, (w, z): -2},
        {(x, z): 2, (w, y): 2},
        {(x, y): 2, (w, z): 2},
        {(w, w): 1, (x, x): -1, (y, y): 1, (z, z): -1},
        {(y, z): 2, (w, x): -2},
        {(x, z): 2, (w, y): -2},
        {(y, z): 2, (w, x): 2},
        {(w, w): 1, (x, x): -1, (y, y): -1, (z, z): 1},
        {(w, w): 1, (x, x): 1, (y, y): 1, (z, z): 1},
    ]


def _qdot_tensor() -> np.ndarray:
    """(4, 4, 3) b with q_dot_i = sum b[i, j, k] q_j w_k, i.e. q_dot = 1/2 q x [0, w]."""
    b = np.zeros((4, 4, 3))
    for j in range(3):
        b[0, 1 + j, j] = -0.5  # -1/2 q_vec . w
        b[1 + j, 0, j] = 0.5  # 1/2 q_w w
    eps = _levi_civita()
    for i in range(3):
        for j in range(3):
            for k in range(3):
                b[1 + i, 1 + j, k] += 0.5 * eps[i, j, k]  # 1/2 q_vec x w
    return b


# Rows of the rigid state y (13,): p 0..2, q 3..6, v 7..9, w 10..12.
_Q0, _NU0, _W0 = 3, 7, 10
# Rows of the quadratic-terms output: 9 homogeneous R entries, |q|^2, q_dot (4), C(nu) (6).
_OUT_R, _OUT_N, _OUT_QDOT, _OUT_C = slice(0, 9), 9, slice(10, 14), slice(14, 20)


def _quadratic_map(m_full: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(I, J, B): every quadratic term of the derivative is B @ (y[I] * y[J]).

    Covers R(q) and |q|^2 (from q_i q_j), q_dot (from q_i w_j) and C(nu) = K(nu, nu) with
    K[i, a, c] = sum_b Bc[i, a, b] M[b, c], since h = M nu.
    """
    coef: dict[tuple[int, int], np.ndarray] = {}

    def add(row: int, i: int, j: int, c: float) -> None:
        key = (min(i, j), max(i, j))
        coef.setdefault(key, np.zeros(20))[row] += c

    for row, terms in enumerate(_rotation_terms()):
        for (i, j), c in terms.items():
            add(row, _Q0 + i, _Q0 + j, c)
    bq = _qdot_tensor()
    for i, j, k in zip(*np.nonzero(bq), strict=True):
        add(10 + int(i), _Q0 + int(j), _W0 + int(k), float(bq[i, j, k]))
    k_c = np.einsum("iab,bc->iac", _coriolis_tensor(), m_full)
    for i, a, c in zip(*np.nonzero(k_c), strict=True):
        add(14 + int(i), _NU0 + int(a), _NU0 + int(c), float(k_c[i, a, c]))
    keys = sorted(coef)
    return (
        np.array([k[0] for k in keys]),
        np.array([k[1] for k in keys]),
        np.stack([coef[k] for k in keys], axis=1),
    )


def stack_states(states: Sequence[BlimpState]) -> np.ndarray:
    """(N, 19) array of BlimpStates."""
    return np.stack([s.x for s in states])


def unstack_states(x: np.ndarray) -> list[BlimpState]:
    """BlimpStates from an (N, 19) array."""
    return [BlimpState(row) for row in np.asarray(x)]


class BatchBlimpModel:
    """N blimps with the same VehicleParams; `step` maps (N, 19) states to (N, 19) states.

    Disturbances: buoyancy offset, helium loss and thrust scale are shared; each vehicle has its
    own gust draw from one seeded generator.
    """

    def __init__(
        self,
        params: VehicleParams | None = None,
        n: int = 1,
        disturbances: DisturbanceParams | None = None,
        seed: int = 0,
    ) -> None:
        p = params if params is not None else VehicleParams()
        self.params = p
        self.n = n
        self.disturbance = DisturbanceProcess(disturbances, seed=seed, n=n)
        self.mass_matrix = mass_matrix(p)
        self.mass_matrix_inv = np.linalg.inv(self.mass_matrix)
        self.allocation = allocation_matrix(p)
        lo, hi = thrust_limits_n(p)
        self._lo, self._hi = lo[:, None], hi[:, None]
        self._mg_n = p.mass_kg * p.g_m_s2
        r1 = cg_offset_m(p)[2]
        # Restoring moment r_g x W = m g r1 (-gb_y, gb_x, 0) for W = m g gb, gb = R^T e3.
        self._restoring_moment = self._mg_n * r1 * np.array(
            [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        )
        self._d_lin = np.concatenate([p.linear_drag_n_s_m, rotational_drag_eff_n_m_s(p)])[:, None]
        self._k_b = p.descent_coeff_n_s2_m2
        self._tau_m_s = p.motor_lag_s
        self._pair_i, self._pair_j, self._quad = _quadratic_map(self.mass_matrix)
        self._d_quad_v = np.array(p.quadratic_drag_n_s2_m2)[:, None]
        self._restoring_cache: tuple[float, np.ndarray] = (math.nan, np.zeros((6, 3)))
        self._target_cache: tuple[np.ndarray, float, np.ndarray] | None = None

    def buoyancy_n(self) -> float:
        """B now: weight + dB_trim + disturbance buoyancy change, N."""
        return self._mg_n + self.params.buoyancy_trim_n + self.disturbance.buoyancy_delta_n

    def _restoring(self) -> np.ndarray:
        """(6, 3) G with g(q) = G @ gb: net weight along gb at the CB, moment of W about the CB."""
        f_net = self._mg_n - self.buoyancy_n()
        if self._restoring_cache[0] != f_net:
            self._restoring_cache = (
                f_net, np.vstack([f_net * np.eye(3), self._restoring_moment])
            )
        return self._restoring_cache[1]

    def _deriv(
        self, y: np.ndarray, wrench: np.ndarray, g_mat: np.ndarray, gust: np.ndarray | None
    ) -> np.ndarray:
        """(13, N) d/dt of rows (p, q, nu) of y (13, N) under the body wrench (6, N)."""
        n = y.shape[1]
        quad = self._quad @ (y[self._pair_i] * y[self._pair_j])
        r = (quad[_OUT_R] / quad[_OUT_N]).reshape(3, 3, n)  # r[i, j] = R_ij per vehicle
        v = y[7:10]
        p_dot = np.einsum("ijn,jn->in", r, v)
        gb = r[2]  # R^T e3: world down in body axes
        rhs = wrench - quad[_OUT_C] - self._d_lin * y[7:13] + g_mat @ gb
        # Quadratic drag on v; descent (k_B v_h^2 world-down) and gusts act at the CB.
        rhs[:3] -= self._d_quad_v * np.abs(v) * v
        rhs[:3] += (self._k_b * (p_dot[0] ** 2 + p_dot[1] ** 2)) * gb
        if gust is not None:
            rhs[:3] += r[0] * gust[0] + r[1] * gust[1]
        return np.concatenate([p_dot, quad[_OUT_QDOT], self.mass_matrix_inv @ rhs])

    def target_thrust_n(self, motor_command_norm: ArrayLike) -> np.ndarray:
        """(N, 6) saturated target thrust times the battery-sag factor."""
        cmd = np.asarray(motor_command_norm, dtype=float)
        if cmd.shape != (self.n, N_MOTORS):
            raise ValueError(f"motor_command_norm must have shape ({self.n}, 6), got {cmd.shape}")
        return command_to_thrust_n(self.params, cmd) * self.disturbance.thrust_scale

    def _target(self, motor_command_norm: ArrayLike) -> np.ndarray:
        """(6, N) target thrust, cached on the command value (commands repeat across steps)."""
        cmd = np.asarray(motor_command_norm, dtype=float)
        scale = self.disturbance.thrust_scale
        cached = self._target_cache
        if (cached is not None and cached[1] == scale and cached[0].shape == cmd.shape
                and np.array_equal(cached[0], cmd)):
            return cached[2]
        target = np.ascontiguousarray(self.target_thrust_n(cmd).T)
        self._target_cache = (cmd.copy(), scale, target)
        return target

    def step(
        self,
        x: np.ndarray,
        motor_command_norm: ArrayLike,
        dt_s: float,
        extra_body_wrench: ArrayLike | None = None,
    ) -> np.ndarray:
        """Advance (N, 19) states by dt_s; extra_body_wrench ((6,) or (N, 6)) is held constant."""
        xt = np.asarray(x, dtype=float).T
        if xt.shape != (STATE_SIZE, self.n):
            raise ValueError(f"x must have shape ({self.n}, {STATE_SIZE}), got {xt.shape[::-1]}")
        target = self._target(motor_command_norm)
        dthrust = np.clip(xt[RIGID_SIZE:], self._lo, self._hi) - target
        w_target = self.allocation @ target
        if extra_body_wrench is not None:
            extra = np.asarray(extra_body_wrench, dtype=float)
            w_target = w_target + (extra[:, None] if extra.ndim == 1 else extra.T)
        w_decay = self.allocation @ dthrust
        e_half = math.exp(-0.5 * dt_s / self._tau_m_s)
        e_full = math.exp(-dt_s / self._tau_m_s)
        g_mat = self._restoring()
        gust = self.disturbance.gust_world_n.T if self.disturbance.has_gusts else None

        y0 = np.ascontiguousarray(xt[:RIGID_SIZE])
        hh = 0.5 * dt_s
        k1 = self._deriv(y0, w_target + w_decay, g_mat, gust)
        w_half = w_target + e_half * w_decay
        k2 = self._deriv(y0 + hh * k1, w_half, g_mat, gust)
        k3 = self._deriv(y0 + hh * k2, w_half, g_mat, gust)
        k4 = self._deriv(y0 + dt_s * k3, w_target + e_full * w_decay, g_mat, gust)
        y1 = y0 + (dt_s / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        y1[3:7] /= np.sqrt(np.einsum("in,in->n", y1[3:7], y1[3:7]))

        out = np.empty((self.n, STATE_SIZE))
        out[:, :RIGID_SIZE] = y1.T
        out[:, RIGID_SIZE:] = (target + e_full * dthrust).T
        self.disturbance.advance(dt_s)
        return out

    def nu_dot(self, x: np.ndarray, extra_body_wrench: ArrayLike | None = None) -> np.ndarray:
        """(N, 6) body accelerations [v_dot; w_dot] at states x with their actual thrust."""
        xt = np.asarray(x, dtype=float).T
        wrench = self.allocation @ xt[RIGID_SIZE:]
        if extra_body_wrench is not None:
            extra = np.asarray(extra_body_wrench, dtype=float)
            wrench = wrench + (extra[:, None] if extra.ndim == 1 else extra.T)
        gust = self.disturbance.gust_world_n.T if self.disturbance.has_gusts else None
        d = self._deriv(np.ascontiguousarray(xt[:RIGID_SIZE]), wrench, self._restoring(), gust)
        return d[7:13].T
