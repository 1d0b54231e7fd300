"""The state of one blimp: the layout of the flat 19-element state vector and `BlimpState`, an
immutable view of it with named parts (position, attitude, velocities, motor thrusts)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from services.common.vehicle import N_MOTORS
from services.driver.physics.kinematics import quaternion_from_euler, rotation_matrix

# Layout of the flat state vector x (19,).
P_SLICE = slice(0, 3)  # CB position in world NED, m
Q_SLICE = slice(3, 7)  # attitude quaternion (w, x, y, z), body to world
V_SLICE = slice(7, 10)  # CB velocity in body axes, m/s
W_SLICE = slice(10, 13)  # body rate (p, q, r), rad/s
NU_SLICE = slice(7, 13)  # nu = [v; w]
THRUST_SLICE = slice(13, 19)  # actual thrust of each motor after lag, N
RIGID_SIZE = 13  # p, q, nu: the part RK4 integrates
STATE_SIZE = 19


@dataclass(frozen=True, slots=True, eq=False)
class BlimpState:
    """Immutable vehicle state backed by one read-only float array `x` of shape (19,).

    Named views: p_m (world NED, m), q (w, x, y, z body to world), v_m_s (body, m/s),
    w_rad_s (body, rad/s), thrust_n (6 motors, N).
    """

    x: np.ndarray

    def __post_init__(self) -> None:
        arr = np.array(self.x, dtype=float)  # always a private copy: the state never aliases
        if arr.shape != (STATE_SIZE,):
            raise ValueError(f"BlimpState.x must have shape ({STATE_SIZE},), got {arr.shape}")
        arr.flags.writeable = False
        object.__setattr__(self, "x", arr)

    @classmethod
    def adopt(cls, arr: np.ndarray) -> BlimpState:
        """Adopt a freshly built array without copying (the model's hot path only: the caller
        must not keep or change `arr`)."""
        state = object.__new__(cls)
        arr.flags.writeable = False
        object.__setattr__(state, "x", arr)
        return state

    @classmethod
    def make(
        cls,
        p_m: ArrayLike = (0.0, 0.0, 0.0),
        q: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        v_m_s: ArrayLike = (0.0, 0.0, 0.0),
        w_rad_s: ArrayLike = (0.0, 0.0, 0.0),
        thrust_n: ArrayLike = (0.0,) * N_MOTORS,
    ) -> BlimpState:
        """Build a state from its parts; q is normalised."""
        qa = np.asarray(q, dtype=float)
        qa = qa / np.linalg.norm(qa)
        return cls(np.concatenate([np.asarray(p_m, float), qa, np.asarray(v_m_s, float),
                                   np.asarray(w_rad_s, float), np.asarray(thrust_n, float)]))

    @classmethod
    def from_euler(
        cls,
        roll_rad: float = 0.0,
        pitch_rad: float = 0.0,
        yaw_rad: float = 0.0,
        p_m: ArrayLike = (0.0, 0.0, 0.0),
        v_m_s: ArrayLike = (0.0, 0.0, 0.0),
        w_rad_s: ArrayLike = (0.0, 0.0, 0.0),
        thrust_n: ArrayLike = (0.0,) * N_MOTORS,
    ) -> BlimpState:
        """Build a state with the attitude given as ZYX Euler angles."""
        return cls.make(p_m, quaternion_from_euler(roll_rad, pitch_rad, yaw_rad), v_m_s, w_rad_s,
                        thrust_n)

    @property
    def p_m(self) -> np.ndarray:
        return self.x[P_SLICE]

    @property
    def q(self) -> np.ndarray:
        return self.x[Q_SLICE]

    @property
    def v_m_s(self) -> np.ndarray:
        return self.x[V_SLICE]

    @property
    def w_rad_s(self) -> np.ndarray:
        return self.x[W_SLICE]

    @property
    def nu(self) -> np.ndarray:
        return self.x[NU_SLICE]

    @property
    def thrust_n(self) -> np.ndarray:
        return self.x[THRUST_SLICE]

    @property
    def euler_rad(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw), ZYX, rad."""
        w, x, y, z = self.x[Q_SLICE].tolist()
        n2 = w * w + x * x + y * y + z * z
        roll = math.atan2(2 * (w * x + y * z), n2 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x) / n2)))
        yaw = math.atan2(2 * (w * z + x * y), n2 - 2 * (y * y + z * z))
        return roll, pitch, yaw

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) body-to-world rotation matrix R(q)."""
        return rotation_matrix(self.q)

    @property
    def v_world_m_s(self) -> np.ndarray:
        """CB velocity in world NED, m/s (R v)."""
        return self.rotation @ self.v_m_s
