"""ASSIST_RATE: the paper's window with the yaw stick read as a turn-rate request.

A variant of ASSIST (not the paper's version, which stays the default): the same command events,
windows and balancing PID; only the yaw axis inside the window differs. The yaw stick implies a
turn rate r_cmd = yaw_norm * max_rate.
- BALANCING: instead of the stick's raw yaw torque, a proportional torque k (r_cmd - omega_z),
  saturated to the stick's own torque magnitude |yaw_norm| Mz_max, so the automatic part can never
  push harder than the pilot asked nor in a window opened with the yaw stick centred.
- STABILISING: the same bang-bang (deadband, hysteresis, motor-lag anticipation, u from the
  remaining authority) on omega_z - r_cmd instead of omega_z.
- IDLE: unchanged, sticks straight; every automatic action stays inside the window.
With the yaw stick centred r_cmd = 0 and both laws reduce exactly to ASSIST's. Pure.
"""

from __future__ import annotations


def rate_command_rad_s(yaw_norm: float, max_yaw_rate_rad_s: float) -> float:
    """The turn rate the yaw stick implies, rad/s (positive: nose right, as the stick)."""
    return yaw_norm * max_yaw_rate_rad_s


def balancing_yaw_torque_n_m(
    omega_z_rad_s: float, r_cmd_rad_s: float, yaw_norm: float, mz_max_n_m: float, kp: float
) -> float:
    """Torque driving omega_z towards r_cmd, clamped to the stick's torque |yaw_norm| Mz_max."""
    limit = abs(yaw_norm) * mz_max_n_m
    mz = kp * (r_cmd_rad_s - omega_z_rad_s)
    return max(-limit, min(limit, mz))
