"""CONTINUOUS: a conventional always-on stabiliser, the peer the assisted laws must beat.

As ArduPilot Blimp's VELOCITY mode or PX4 Stabilized: the sticks are setpoints and the loops own
the actuators all the time. Surge/sway stick -> pitch/roll target (the balancing PID, run
continuously, around the commanded force); yaw stick -> yaw-rate setpoint, tracked by a PI whose
output is limited to the yaw torque the mixer has left after the translation. Its own gains and
limits (params section `continuous`).
"""

from __future__ import annotations

from services.controller.balancing import AxisPid, BalancingController
from services.controller.laws import Demand, LawContext, balance_step
from services.controller.mixer import Mixer
from services.controller.params import ContinuousParams


class ContinuousLaw:
    windowed = False
    release_tail_s = 0.0
    tail_fade_s = 0.0
    protect_window = False

    def __init__(self, p: ContinuousParams, mixer: Mixer) -> None:
        self._mixer = mixer
        self._pid = BalancingController.from_params(p)
        # Limits on the yaw PI are set per step from the mixer's remaining yaw authority.
        self._yaw = AxisPid(
            p.yaw_rate_kp_n_m_s_per_rad, p.yaw_rate_ki_n_m_per_rad, 0.0, float("inf"), float("inf")
        )
        self._max_rate_rad_s = p.max_yaw_rate_rad_s
        self._fx_n = p.planar_authority_fraction * mixer.fx_max_n
        self._fy_n = p.planar_authority_fraction * mixer.fy_max_n

    def reset(self) -> None:
        self._pid.reset()
        self._yaw.reset()

    def integrators(self) -> dict[str, float]:
        return {
            "pitch": self._pid.pitch.integral,
            "roll": self._pid.roll.integral,
            "yaw_rate": self._yaw.integral,
        }

    def demand(self, ctx: LawContext) -> Demand:
        surge, sway, _, yaw = ctx.sticks
        bal = balance_step(self._pid, ctx, surge, sway)
        fx = surge * self._fx_n + bal.delta_fx_n
        fy = sway * self._fy_n + bal.delta_fy_n
        setpoint = yaw * self._max_rate_rad_s
        pid = self._yaw
        pid.output_limit = max(self._mixer.yaw_authority_n_m(fx, fy), 1e-12)
        pid.integrator_limit = pid.output_limit
        mz = pid.update(ctx.yaw_rate_rad_s - setpoint, 0.0, ctx.dt_s)
        return Demand(
            fx_n=fx,
            fy_n=fy,
            fz_n=ctx.fz_n,
            mz_n_m=mz,
            pitch_target_rad=bal.pitch_target_rad,
            pitch_error_rad=bal.pitch_error_rad,
            balance_force_n=bal.delta_fx_n,
            automatic_mz_n_m=mz,
            automatic_fx_n=bal.delta_fx_n,
            automatic_fy_n=bal.delta_fy_n,
            rate_setpoint_rad_s=setpoint,
        )
