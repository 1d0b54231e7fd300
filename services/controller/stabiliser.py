"""The stabilising controller: bang-bang yaw torque driving omega_z to zero, anticipating motor lag.

Paper: tau_z = -u sign(omega_z), the time-optimal law for removing a pure rotation. Refinements:
- Anticipation: the motors follow their command with a first-order lag tau_m, so torque already
  commanded keeps arriving after the command changes. `YawLagModel` replays the commanded yaw
  torque through that lag (pure, from the command history); if the command went to zero now, the
  torque still in the motors would add Mz_lag tau_m / Iz to omega_z. The switch acts on
  omega_z + that term, so the bang-bang lets go early instead of overshooting and chattering.
- Deadband and hysteresis (a Schmitt trigger on the anticipated rate): start pushing when it
  exceeds deadband + hysteresis, stop when it falls inside the deadband; in between hold only a
  push that still opposes the rotation. Gyro noise far smaller than the hysteresis cannot toggle it.
"""

from __future__ import annotations

import math


class YawLagModel:
    """First-order estimate of the yaw torque the lagging motors are actually delivering, N m."""

    __slots__ = ("tau_s", "_mz_n_m")

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self._mz_n_m = 0.0

    @property
    def torque_n_m(self) -> float:
        return self._mz_n_m

    def reset(self) -> None:
        self._mz_n_m = 0.0

    def update(self, commanded_mz_n_m: float, dt_s: float) -> float:
        """Advance the lag by dt under the command held over that interval (exact for a step)."""
        if dt_s <= 0.0:
            return self._mz_n_m
        if self.tau_s <= 0.0:
            self._mz_n_m = commanded_mz_n_m
        else:
            a = math.exp(-dt_s / self.tau_s)
            self._mz_n_m = commanded_mz_n_m + (self._mz_n_m - commanded_mz_n_m) * a
        return self._mz_n_m

    def pending_rate_rad_s(self, yaw_inertia_kg_m2: float) -> float:
        """Yaw rate the lagging torque will still add if the command drops to zero now."""
        return self._mz_n_m * self.tau_s / yaw_inertia_kg_m2


class BangBangStabiliser:
    """Schmitt-trigger bang-bang on the anticipated yaw rate."""

    __slots__ = ("deadband_rad_s", "hysteresis_rad_s", "_sign")

    def __init__(self, deadband_rad_s: float, hysteresis_rad_s: float) -> None:
        self.deadband_rad_s = deadband_rad_s
        self.hysteresis_rad_s = hysteresis_rad_s
        self._sign = 0.0
        """Sign of the torque being applied: -1, 0 or +1."""

    @property
    def active(self) -> bool:
        return self._sign != 0.0

    def reset(self) -> None:
        self._sign = 0.0

    def update(self, omega_z_rad_s: float, pending_rate_rad_s: float, u_n_m: float) -> float:
        """Torque command, N m: -u sign(omega_anticipated) outside the deadband, else 0."""
        w = omega_z_rad_s + pending_rate_rad_s
        on = self.deadband_rad_s + self.hysteresis_rad_s
        off = self.deadband_rad_s
        if w > on:
            self._sign = -1.0
        elif w < -on:
            self._sign = 1.0
        elif self._sign < 0.0:
            if w <= off:
                self._sign = 0.0
        elif self._sign > 0.0 and w >= -off:
            self._sign = 0.0
        return self._sign * u_n_m
