"""ASSIST_RATE: the paper's window with the yaw stick read as a turn-rate request inside it.

A variant of ASSIST (assist.py): the same events, windows and balancing PID; only yaw inside the
window differs. The stick implies r_cmd = yaw_norm * max_rate.
- BALANCING: a proportional torque k (r_cmd - omega_z), saturated to the stick's own torque
  |yaw_norm| Mz_max, so the automatic part never pushes harder than the pilot asked, nor in a
  window opened with the yaw stick centred.
- STABILISING: the same bang-bang on omega_z - r_cmd instead of omega_z.
- IDLE: unchanged, sticks straight.
With the yaw stick centred both reduce exactly to ASSIST's. Pure.
"""

from __future__ import annotations

from services.controller.laws import LawContext
from services.controller.laws.assist import AssistLaw
from services.controller.mixer import Mixer
from services.controller.params import AssistRateParams, BalancingParams, StabiliserParams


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


class AssistRateLaw(AssistLaw):
    def __init__(
        self,
        rate: AssistRateParams,
        balancing: BalancingParams,
        stabiliser: StabiliserParams,
        mixer: Mixer,
    ) -> None:
        super().__init__(balancing, stabiliser, mixer)
        self._max_rate_rad_s = rate.max_yaw_rate_rad_s
        self._kp = rate.yaw_kp_n_m_s_per_rad

    def rate_request_rad_s(self, yaw_norm: float) -> float:
        return rate_command_rad_s(yaw_norm, self._max_rate_rad_s)

    def balancing_yaw_n_m(self, ctx: LawContext, rate_request_rad_s: float) -> float:
        return balancing_yaw_torque_n_m(
            ctx.yaw_rate_rad_s,
            rate_request_rad_s,
            ctx.sticks[3],
            self._mixer.mz_max_n_m,
            self._kp,
        )
