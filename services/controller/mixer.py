"""The mixer: body demand (Fx, Fy, Fz, Mz) to six normalised motors, translation before yaw.

The four one-way corner thrusters carry Fx, Fy and Mz (3 equations, 4 unknowns); the two vertical
thrusters carry Fz. The blimp is underactuated: the corners sit r2 below the CB, so their pitch
and roll moments (My = r2 Fx, Mx = -r2 Fy) come with the planar force and are not controllable
on their own; that is what the balancing controller works with.

Allocation, exact when feasible: T = P w + d n, with P the pseudo-inverse of the corners' (Fx, Fy,
Mz) rows of `allocation_matrix` and n their null vector (all four thrusters equally: no net force
or yaw). Because n is uniform, a wrench is feasible iff the spread max(Pw) - min(Pw) fits in the
thrust range, and d is chosen for the least total thrust (the weakest corner at zero).
Priority: the pilot's translational command is served first (scaled down along its own direction
if it alone does not fit); yaw torque gets what is left, and that remaining yaw authority is
reported so the stabiliser can use it as its bang-bang amplitude u.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.vehicle import (
    HORIZONTAL_MOTORS,
    VERTICAL_MOTORS,
    VehicleParams,
    allocation_matrix,
    thrust_limits_n,
)

_ROW_FX, _ROW_FY, _ROW_FZ, _ROW_MZ = 0, 1, 2, 5
_REL_TOL = 1e-9


@dataclass(slots=True)
class MixResult:
    """Motor outputs for one demand and how far the demand was met."""

    throttle_norm: tuple[float, float, float, float, float, float]
    thrust_n: tuple[float, float, float, float, float, float]
    fx_n: float
    """Delivered body forces and yaw torque (equal to the demand unless saturated)."""
    fy_n: float
    fz_n: float
    mz_n_m: float
    yaw_authority_n_m: float
    """Largest |Mz| still available after the translational command, N m (either sign)."""
    saturated_translation: bool
    saturated_yaw: bool
    saturated_vertical: bool

    @property
    def saturated(self) -> bool:
        return self.saturated_translation or self.saturated_yaw or self.saturated_vertical


class Mixer:
    """Allocation for one vehicle; the heavy algebra is done once, the hot path is plain floats."""

    __slots__ = (
        "_p_fx",
        "_p_fy",
        "_p_mz",
        "_pairs",
        "_tmax_h",
        "_tmax_v_up",
        "_tmax_v_dn",
        "_fz_per_vertical",
        "fx_max_n",
        "fy_max_n",
        "mz_max_n_m",
        "fz_up_max_n",
        "fz_down_max_n",
    )

    def __init__(self, vehicle: VehicleParams) -> None:
        b = allocation_matrix(vehicle)
        lo, hi = thrust_limits_n(vehicle)
        corners = list(HORIZONTAL_MOTORS)
        verticals = list(VERTICAL_MOTORS)
        a = b[np.ix_([_ROW_FX, _ROW_FY, _ROW_MZ], corners)]
        if np.linalg.matrix_rank(a) != 3:
            raise ValueError("corner thrusters cannot produce Fx, Fy and Mz independently")
        p = np.linalg.pinv(a)  # (4, 3)
        null = np.linalg.svd(a)[2][-1]
        null = null / null[np.argmax(np.abs(null))]
        if not np.allclose(null, null[0]) or np.any(lo[corners] != 0.0):
            raise ValueError("mixer assumes one-way corners whose null space is all-equal thrust")
        if not np.allclose(hi[corners], hi[corners[0]]):
            raise ValueError("mixer assumes equal corner thrust limits")
        if np.any(np.abs(b[np.ix_([_ROW_FX, _ROW_FY, _ROW_MZ], verticals)]) > 1e-12):
            raise ValueError("mixer assumes the vertical thrusters give no planar force or yaw")
        fz_col = b[_ROW_FZ, verticals]
        if not np.allclose(fz_col, fz_col[0]) or fz_col[0] >= 0.0:
            raise ValueError("mixer assumes both vertical thrusters push up (-z) alike")
        self._fz_per_vertical = float(fz_col[0])  # body Fz per newton of one vertical (-1)
        self._p_fx = tuple(float(x) for x in p[:, 0])
        self._p_fy = tuple(float(x) for x in p[:, 1])
        self._p_mz = tuple(float(x) for x in p[:, 2])
        # Pairs (i, j) with y_i > y_j: +Mz raises thruster i relative to j.
        self._pairs = tuple(
            (i, j, self._p_mz[i] - self._p_mz[j])
            for i in range(4)
            for j in range(4)
            if self._p_mz[i] - self._p_mz[j] > 1e-12
        )
        self._tmax_h = float(hi[corners[0]])
        self._tmax_v_up = vehicle.tmax_v_up_n
        self._tmax_v_dn = vehicle.tmax_v_dn_n
        # Full authority of each axis alone (used to scale sticks in MANUAL and the feed-forward).
        self.fx_max_n = self._tmax_h / float(np.ptp(p[:, 0]))
        self.fy_max_n = self._tmax_h / float(np.ptp(p[:, 1]))
        self.mz_max_n_m = self._tmax_h / float(np.ptp(p[:, 2]))
        self.fz_up_max_n = 2.0 * self._tmax_v_up
        self.fz_down_max_n = 2.0 * self._tmax_v_dn

    def yaw_authority_n_m(self, fx_n: float, fy_n: float) -> float:
        """Largest |Mz| available on top of (Fx, Fy) after their own scaling, N m."""
        t, _ = self._translation(fx_n, fy_n)
        pos, neg = self._yaw_limits(t)
        return min(pos, neg)

    def mix(self, fx_n: float, fy_n: float, fz_n: float, mz_n_m: float) -> MixResult:
        """Allocate the demand; translation first, then yaw with what is left, verticals for Fz."""
        t, scale = self._translation(fx_n, fy_n)
        sat_t = scale < 1.0
        mz_pos, mz_neg = self._yaw_limits(t)
        mz = mz_n_m
        sat_y = False
        if mz > mz_pos:
            mz, sat_y = mz_pos, mz_n_m - mz_pos > _REL_TOL * self.mz_max_n_m
        elif mz < -mz_neg:
            mz, sat_y = -mz_neg, -mz_neg - mz_n_m > _REL_TOL * self.mz_max_n_m
        py = self._p_mz
        v0 = t[0] + py[0] * mz
        v1 = t[1] + py[1] * mz
        v2 = t[2] + py[2] * mz
        v3 = t[3] + py[3] * mz
        base = min(v0, v1, v2, v3)
        tmax = self._tmax_h
        c0 = _clip(v0 - base, 0.0, tmax)
        c1 = _clip(v1 - base, 0.0, tmax)
        c2 = _clip(v2 - base, 0.0, tmax)
        c3 = _clip(v3 - base, 0.0, tmax)

        # Verticals: equal share of Fz, each within its own up/down range.
        per = fz_n / self._fz_per_vertical / 2.0
        vert = _clip(per, -self._tmax_v_dn, self._tmax_v_up)
        sat_v = abs(vert - per) > _REL_TOL * self._tmax_v_up
        vert += 0.0  # -0.0 (from a zero demand) reads as 0.0
        v_norm = vert / self._tmax_v_up if vert >= 0.0 else vert / self._tmax_v_dn

        return MixResult(
            throttle_norm=(c0 / tmax, c1 / tmax, c2 / tmax, c3 / tmax, v_norm, v_norm),
            thrust_n=(c0, c1, c2, c3, vert, vert),
            fx_n=fx_n * scale,
            fy_n=fy_n * scale,
            fz_n=2.0 * vert * self._fz_per_vertical,
            mz_n_m=mz,
            yaw_authority_n_m=min(mz_pos, mz_neg),
            saturated_translation=sat_t,
            saturated_yaw=sat_y,
            saturated_vertical=sat_v,
        )

    def _translation(
        self, fx_n: float, fy_n: float
    ) -> tuple[tuple[float, float, float, float], float]:
        px, pyy = self._p_fx, self._p_fy
        t = (
            px[0] * fx_n + pyy[0] * fy_n,
            px[1] * fx_n + pyy[1] * fy_n,
            px[2] * fx_n + pyy[2] * fy_n,
            px[3] * fx_n + pyy[3] * fy_n,
        )
        spread = max(t) - min(t)
        if spread <= self._tmax_h * (1.0 + _REL_TOL):
            return t, 1.0
        scale = self._tmax_h / spread
        return (t[0] * scale, t[1] * scale, t[2] * scale, t[3] * scale), scale

    def _yaw_limits(self, t: tuple[float, float, float, float]) -> tuple[float, float]:
        """(max +Mz, max -Mz) that keep every corner within range on top of thrusts t."""
        tmax = self._tmax_h
        pos = neg = float("inf")
        for i, j, dy in self._pairs:
            # +Mz: (t_i - t_j) + Mz dy <= tmax ; -Mz: (t_j - t_i) + Mz dy <= tmax
            dp = (tmax - (t[i] - t[j])) / dy
            dn = (tmax - (t[j] - t[i])) / dy
            if dp < pos:
                pos = dp
            if dn < neg:
                neg = dn
        return max(pos, 0.0), max(neg, 0.0)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)
