"""ASSIST_RATE: the paper's window with the yaw stick read as a turn-rate request inside it.

A variant of ASSIST (assist.py): the same events, windows and balancing PID; only yaw inside the
window differs. The stick implies r_cmd = yaw_norm * max_rate.
- BALANCING: a proportional torque k (r_cmd - omega_z), saturated to the stick's own torque
  |yaw_norm| Mz_max, so the automatic part never pushes harder than the pilot asked, nor in a
  window opened with the yaw stick centred.
- STABILISING: the same bang-bang on omega_z - r_cmd instead of omega_z.
- IDLE: unchanged, sticks straight.
With the yaw stick centred both reduce exactly to ASSIST's. Entering mid-turn (`enter`), the
rate request starts from the measured yaw rate and joins the stick's at
`transfer.yaw_accel_rad_s2`, so a switch from a faster turn does not brake at full authority
(from neutral motors it starts at the stick's request, as ASSIST does). Pure.
"""

from __future__ import annotations

from services.common.vehicle import VehicleParams
from services.controller.laws import Demand, EntryState, LawContext, join_rate
from services.controller.laws.assist import AssistLaw
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams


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
    # Its declared window policy (as flown and measured before ASSIST's window section became
    # the paper's literal reading): windows back to back while a stick is held, PID through.
    hand_back = "repeat"
    pid_in_stabilising = True

    def __init__(self, params: ControllerParams, mixer: Mixer, vehicle: VehicleParams) -> None:
        self._joining: float | None = None
        """The rate request while it joins the stick's after `enter` (None: joined)."""
        super().__init__(params, mixer, vehicle)

    def configure(self, params: ControllerParams) -> None:
        super().configure(params)
        rate = params.assist_rate
        self._max_rate_rad_s = rate.max_yaw_rate_rad_s
        self._kp = rate.yaw_kp_n_m_s_per_rad
        self._accel = params.transfer.yaw_accel_rad_s2

    def enter(self, entry: EntryState) -> str | None:
        super().enter(entry)
        # From another mode: continue its turn. From neutral motors (arming, a recovery; the
        # sticks centred): no join, so the law is ASSIST's exactly with the yaw stick centred.
        # (A measured rate beyond the stick's range too: it is joined gently all the same.)
        self._joining = None if entry.from_neutral else entry.yaw_rate_rad_s
        return None

    def exit(self) -> None:
        super().exit()
        self._joining = None

    def demand(self, ctx: LawContext) -> Demand:
        if self._joining is not None:
            target = rate_command_rad_s(ctx.sticks[3], self._max_rate_rad_s)
            self._joining = join_rate(self._joining, target, self._accel, ctx.dt_s)
            if self._joining == target:
                self._joining = None
        return super().demand(ctx)

    def rate_request_rad_s(self, yaw_norm: float) -> float:
        if self._joining is not None:
            return self._joining
        return rate_command_rad_s(yaw_norm, self._max_rate_rad_s)

    def balancing_yaw_n_m(self, ctx: LawContext, rate_request_rad_s: float) -> float:
        return balancing_yaw_torque_n_m(
            ctx.yaw_rate_rad_s,
            rate_request_rad_s,
            ctx.sticks[3],
            self._mixer.mz_max_n_m,
            self._kp,
        )


LAW = AssistRateLaw
