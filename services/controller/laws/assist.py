"""ASSIST: the paper's hybrid controller with the preemptive mechanism, read in one place.

A command event opens a window of T_w = 200 ms (services/controller/interaction.py decides events,
phases and the per-phase policy; this law decides what each phase commands):
- BALANCING (first 100 ms): the pilot's planar command at `planar_authority_fraction` of full
  force plus the balancing PID's correction, delta_f = -Kp dtheta - Ki int(dtheta) - Kd
  dtheta_dot, around the pitch theta0 the surge stick asks for (the same law on roll for sway);
  the yaw stick's torque is mixed after the translation.
- STABILISING (next 100 ms): the bang-bang tau_z = -u sign(omega_z), u = the yaw torque the
  mixer has left after the translation, switching on omega_z plus the rate the lagging motors
  will still add (stabiliser.py); the PID continues if `window.pid_in_stabilising_phase`.
- IDLE (control handed back): the sticks straight, at MANUAL's full authority.
A new surge (sway) movement resets the pitch (roll) integrator: its target moved. Yaw and heave
events keep them. The heave stick drives the verticals in every phase.
Entering mid-flight (`enter`): the PID's integrators are seeded so its first output is the
correction the motors were getting (none from MANUAL or neutral), the bang-bang starts idle.
"""

from __future__ import annotations

from schemas.common import WindowPhase
from services.common.vehicle import VehicleParams
from services.controller.balancing import BalanceOutput, BalancingController
from services.controller.laws import Demand, EntryState, LawContext, windowed_balance
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams
from services.controller.stabiliser import BangBangStabiliser


class AssistLaw:
    windowed = True
    release_tail_s = 0.0
    tail_fade_s = 0.0
    protect_window = False
    # The paper's window, read from the `window` section (its defaults are the paper's; every
    # departure is a named preset, services/controller/presets.py).
    hand_back: str | None = None
    pid_in_stabilising: bool | None = None

    def __init__(self, params: ControllerParams, mixer: Mixer, vehicle: VehicleParams) -> None:
        self._mixer = mixer
        self._pid = BalancingController.from_params(params.balancing)
        self._bang = BangBangStabiliser(params.stabiliser.deadband_rad_s,
                                        params.stabiliser.hysteresis_rad_s)
        self._planar_command = True
        """The running window executes a planar command (False: a button or mode window)."""
        self.configure(params)

    def configure(self, params: ControllerParams) -> None:
        balancing, stabiliser, mixer = params.balancing, params.stabiliser, self._mixer
        self._pid.retune(balancing)
        self._bang.deadband_rad_s = stabiliser.deadband_rad_s
        self._bang.hysteresis_rad_s = stabiliser.hysteresis_rad_s
        self._u_fraction = stabiliser.u_fraction
        # One window per event (the paper): the window drives the thrust around the stick's own
        # force, the one the pilot has after it, so the hand-back is not a step in authority.
        # Windows back to back: `planar_authority_fraction`, headroom for the PID.
        literal = (self.hand_back or params.window.hand_back) == "literal"
        self._literal = literal
        fraction = 1.0 if literal else balancing.planar_authority_fraction
        self._fx_n = fraction * mixer.fx_max_n
        self._fy_n = fraction * mixer.fy_max_n

    def enter(self, entry: EntryState) -> str | None:
        surge, sway, _, _ = entry.sticks
        self._pid.seed(surge, sway, entry.pitch_rad, entry.roll_rad, entry.pitch_rate_rad_s,
                       entry.roll_rate_rad_s, entry.feedback_fx_n, entry.feedback_fy_n)
        self._bang.reset()
        return None

    def exit(self) -> None:
        self._bang.reset()

    def integrators(self) -> dict[str, float]:
        return {"pitch": self._pid.pitch.integral, "roll": self._pid.roll.integral}

    def rate_request_rad_s(self, yaw_norm: float) -> float:
        """The turn rate the window regulates to: none in the paper (omega_z -> 0)."""
        return 0.0

    def balancing_yaw_n_m(self, ctx: LawContext, rate_request_rad_s: float) -> float:
        """The yaw torque of the balancing phase: the stick's own (the paper)."""
        return ctx.sticks[3] * self._mixer.mz_max_n_m

    def demand(self, ctx: LawContext) -> Demand:
        w, mixer = ctx.window, self._mixer
        surge, sway, _, yaw = ctx.sticks
        if w.phase is WindowPhase.IDLE:
            self._bang.reset()
            bal = self._pid.idle_output(surge, sway, ctx.pitch_rad, ctx.roll_rad)
            fx, fy = surge * mixer.fx_max_n, sway * mixer.fy_max_n
            return self._out(ctx, fx, fy, yaw * mixer.mz_max_n_m, bal, 0.0, 0.0, 0.0)
        if w.opened_now:
            # A window a button or a mode change opened (no stick moved) has no new planar
            # command for the balancing controller to execute: under the paper's reading its
            # PID keeps its trim (a mode switch is then not a push on the swing the old mode
            # left). Windows back to back (the held-repeat reading) keep balancing.
            self._planar_command = (not self._literal or any(w.event_axes)
                                    or not w.event)
        if self._planar_command:
            bal = windowed_balance(self._pid, ctx, w, surge, sway)
        else:
            idle = self._pid.idle_output(surge, sway, ctx.pitch_rad, ctx.roll_rad)
            bal = BalanceOutput(self._pid.pitch.integral, self._pid.roll.integral,
                                idle.pitch_target_rad, idle.pitch_error_rad,
                                idle.roll_target_rad, idle.roll_error_rad)
        fx = surge * self._fx_n + bal.delta_fx_n
        fy = sway * self._fy_n + bal.delta_fy_n
        r_cmd = self.rate_request_rad_s(yaw)
        stab = 0.0
        if w.phase is WindowPhase.BALANCING:
            self._bang.reset()
            mz = self.balancing_yaw_n_m(ctx, r_cmd)
            auto = mz - yaw * mixer.mz_max_n_m  # 0 in the paper's law
        elif not w.stabilising_active:  # released early: the lagging motors finish the push
            self._bang.reset()
            mz = auto = 0.0
        else:
            u = self._u_fraction * mixer.yaw_authority_n_m(fx, fy)
            stab = self._bang.update(ctx.yaw_rate_rad_s - r_cmd, ctx.pending_yaw_rate_rad_s, u)
            mz = auto = stab
        return self._out(ctx, fx, fy, mz, bal, stab, r_cmd, auto)

    def _out(
        self,
        ctx: LawContext,
        fx: float,
        fy: float,
        mz: float,
        bal: BalanceOutput,
        stab: float,
        r_cmd: float,
        auto_mz: float,
    ) -> Demand:
        return Demand(
            fx_n=fx,
            fy_n=fy,
            fz_n=ctx.fz_n,
            mz_n_m=mz,
            pitch_target_rad=bal.pitch_target_rad,
            pitch_error_rad=bal.pitch_error_rad,
            balance_force_n=bal.delta_fx_n,
            stabiliser_torque_n_m=stab,
            stabiliser_active=self._bang.active and ctx.window.phase is WindowPhase.STABILISING,
            automatic_mz_n_m=auto_mz,
            automatic_fx_n=bal.delta_fx_n,
            automatic_fy_n=bal.delta_fy_n,
            rate_setpoint_rad_s=r_cmd,
        )


LAW = AssistLaw
