"""CONTINUOUS: a conventional always-on stabiliser, the peer the assisted laws must beat.

As ArduPilot Blimp's VELOCITY mode or PX4 Stabilized: the sticks are setpoints and the loops own
the actuators all the time. Surge/sway stick -> pitch/roll target (the balancing PID, run
continuously, around the commanded force); yaw stick -> yaw-rate setpoint, tracked by a PI whose
output is limited to the yaw torque the mixer has left after the translation. Its own gains and
limits (params section `continuous`). Entering mid-flight (`enter`): the yaw-rate setpoint
starts at the measured rate and joins the stick's at `transfer.yaw_accel_rad_s2`, and the
integrators are seeded so the first output is what the motors were getting (bumpless transfer,
as ArduPilot's modes initialise their controllers from the current state).
"""

from __future__ import annotations

from services.common.vehicle import VehicleParams
from services.controller.balancing import AxisPid, BalancingController
from services.controller.laws import Demand, EntryState, LawContext, balance_step, join_rate
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams


class ContinuousLaw:
    windowed = False
    release_tail_s = 0.0
    tail_fade_s = 0.0
    protect_window = False
    hand_back = None
    pid_in_stabilising = None

    def __init__(self, params: ControllerParams, mixer: Mixer, vehicle: VehicleParams) -> None:
        self._mixer = mixer
        p = params.continuous
        self._pid = BalancingController.from_params(p)
        # Limits on the yaw PI are set per step from the mixer's remaining yaw authority.
        self._yaw = AxisPid(
            p.yaw_rate_kp_n_m_s_per_rad, p.yaw_rate_ki_n_m_per_rad, 0.0, float("inf"), float("inf")
        )
        self._joining: float | None = None
        """The setpoint while it joins the stick's after `enter` (None: joined)."""
        self.configure(params)

    def configure(self, params: ControllerParams) -> None:
        p, mixer = params.continuous, self._mixer
        self._pid.retune(p)
        self._yaw.kp, self._yaw.ki = p.yaw_rate_kp_n_m_s_per_rad, p.yaw_rate_ki_n_m_per_rad
        self._max_rate_rad_s = p.max_yaw_rate_rad_s
        self._accel = params.transfer.yaw_accel_rad_s2
        self._fx_n = p.planar_authority_fraction * mixer.fx_max_n
        self._fy_n = p.planar_authority_fraction * mixer.fy_max_n

    def enter(self, entry: EntryState) -> str | None:
        surge, sway, _, _ = entry.sticks
        self._pid.seed(surge, sway, entry.pitch_rad, entry.roll_rad, entry.pitch_rate_rad_s,
                       entry.roll_rate_rad_s, entry.feedback_fx_n, entry.feedback_fy_n)
        self._joining = entry.yaw_rate_rad_s  # beyond the stick's range too: joined gently
        # The integral that gives the torque being delivered at this error (0 unless the
        # measured rate is beyond the stick's range).
        self._yaw.integrator_limit = float("inf")
        self._yaw.seed(entry.delivered_mz_n_m, entry.yaw_rate_rad_s - self._joining, 0.0)
        return None

    def exit(self) -> None:
        self._joining = None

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
        if self._joining is not None:
            self._joining = join_rate(self._joining, setpoint, self._accel, ctx.dt_s)
            setpoint = self._joining
            if setpoint == yaw * self._max_rate_rad_s:
                self._joining = None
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


LAW = ContinuousLaw
