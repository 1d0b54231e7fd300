"""ASSIST_TURN (the default): a turn-rate stick map the pilot owns, feedback only in the window.

The paper's idea (automatic action only inside the human's window) with a stick a person can turn
with. The sticks act through one fixed map in every phase, which depends on the sticks alone:
- yaw stick -> requested rate r_cmd = yaw * max_yaw_rate. A reference rate r_ref follows r_cmd
  (time constant `rate_time_constant_s`, at most `yaw_accel_rad_s2`), and the map commands the
  torque that turns the modelled blimp along it: Iz dr_ref/dt + D_z r_ref (D_z: the vehicle's
  yaw drag, Dwz + Dvx r3^2). A held stick holds its rate by itself; a centred stick brakes the
  turn by itself.
- surge/sway -> `planar_authority_fraction` of full force (the same in every phase, so the
  window's boundaries cannot be felt as a change of authority).
Inside a window (opened by the pilot's events, repeated while a stick is held, and continued for
`release_tail_s` after the sticks centre) feedback on the measured state is added, weighted by
the window's `fade` (1, falling to 0 over the tail's last `tail_fade_s`):
- BALANCING: the balancing PID around theta0 (as ASSIST), and k (r_ref - omega_z) on yaw.
- STABILISING: the bang-bang on omega_z - r_ref (the yaw oscillation and the map's model error),
  with u the yaw authority left after the translation, and the PID if pid_in_stabilising_phase.
- IDLE: the map alone.
In the release tail (`tail_balance = damp`) the pitch and roll loops hold nothing: they only damp
the swing, Kd on the gyro's pitch and roll rates less their slow means (the gyro's bias), about
wherever the vehicle balances as it coasts. The force the tail fades out is then the damping of
what swing is left, not a held balance (holding the pitch target while the blimp still coasts
takes a steady force, and releasing it at the tail's end set the pendulum swinging towards the
coasting balance; 'hold' keeps that behaviour).
With the yaw stick clearly deflected (|yaw| > `deflected_yaw_norm`), the yaw torque never points
against the stick by more than `opposing_torque_fraction` of the full yaw couple, in every phase:
the map's reference slows a turn no faster than that torque and the yaw drag slow the vehicle
(so it stays what the vehicle does), and the feedback is cut where it would push further. An
overshoot while the stick is held is then left to the drag and to the pilot, who owns the stick:
easing it under the threshold gives the feedback its full braking back.
Entering mid-flight (`enter`): the rate reference starts at the measured yaw rate (so a switch
mid-turn holds the turn and joins the stick's rate at the map's own acceleration limit instead
of starting from rest, which asked for full reverse torque), and the PID's integrators are
seeded with the correction the motors were getting. From neutral motors (arming, a failsafe
recovery) the reference starts at rest, as the map depends on the sticks alone. Pure.
"""

from __future__ import annotations

from schemas.common import WindowPhase
from services.common.vehicle import VehicleParams
from services.controller.balancing import BalancingController
from services.controller.laws import Demand, EntryState, LawContext, windowed_balance
from services.controller.mixer import Mixer
from services.controller.params import BalancingParams, ControllerParams
from services.controller.shaping import ZvShaper, swing_of
from services.controller.stabiliser import BangBangStabiliser

TAIL_RATE_MEAN_SWING_PERIODS = 2.0
"""Time constant of the slow mean of the gyro's pitch and roll rates the tail's damper removes,
in free-swing periods of the vehicle: two, so the swing itself passes (gain 0.99, 5 deg of lead
at the swing's frequency) and what is left is the gyro's bias (a pendulum's mean rate is zero)."""
JOINED_RAD_S = 0.01
"""The reference counts as joined to the stick's rate within this, rad/s (below gyro noise)."""
JOIN_STICK_MOVE_NORM = 0.05
"""A yaw stick move beyond this since `enter` ends the gentle join (the events' threshold)."""


def yaw_drag_n_m_s(vehicle: VehicleParams) -> float:
    """The yaw drag the map assumes, N m s/rad: Dwz plus the thruster ring's Dvx r3^2."""
    return vehicle.rotational_drag_n_m_s[2] + vehicle.linear_drag_n_s_m[0] * vehicle.r3_m**2


def _own_balancing(params: ControllerParams) -> BalancingParams:
    """The balancing PID's gains with ASSIST_TURN's own pitch-rate damping in its windows
    (turn.pitch_kd_n_s_per_rad in place of balancing.kd_n_s_per_rad, which stays ASSIST's)."""
    return params.balancing.model_copy(update={"kd_n_s_per_rad": params.turn.pitch_kd_n_s_per_rad})


class AssistTurnLaw:
    windowed = True
    # Its declared window policy: `turn.hand_back` (its stick map runs in every phase, so
    # back-to-back windows cannot be felt as a change of authority), the PID through the
    # stabilising phase.
    hand_back = "repeat"
    pid_in_stabilising = True

    def __init__(self, params: ControllerParams, mixer: Mixer, vehicle: VehicleParams) -> None:
        self._mixer = mixer
        self._vehicle = vehicle
        self._iz = vehicle.inertia_cg_kg_m2[2]
        self._pid = BalancingController.from_params(_own_balancing(params))
        self._bang = BangBangStabiliser(params.stabiliser.deadband_rad_s,
                                        params.stabiliser.hysteresis_rad_s)
        self._r_ref = 0.0
        self._accel = 0.0
        self._rate_mean = (0.0, 0.0)
        """Slow means of the measured pitch and roll rates (their bias), rad/s."""
        self._joining_yaw: float | None = None
        """The yaw stick at `enter` while the reference joins its rate (None: joined)."""
        period_s, zeta = swing_of(vehicle)
        self._rate_mean_tc_s = TAIL_RATE_MEAN_SWING_PERIODS * period_s
        self._shapers = (ZvShaper(period_s, zeta), ZvShaper(period_s, zeta),
                         ZvShaper(period_s, zeta))
        """Surge, sway and the requested turn rate (turn.shaping = 'zv')."""
        self.configure(params)

    def configure(self, params: ControllerParams) -> None:
        turn, balancing, stabiliser, mixer = (params.turn, _own_balancing(params),
                                              params.stabiliser, self._mixer)
        self.release_tail_s = turn.release_tail_s
        self.tail_fade_s = turn.tail_fade_s
        self.protect_window = turn.protect_window
        self.hand_back = turn.hand_back
        self._expo = turn.expo
        self._shaping = turn.shaping == "zv"
        self._pid.retune(balancing)
        self._bang.deadband_rad_s = stabiliser.deadband_rad_s
        self._bang.hysteresis_rad_s = stabiliser.hysteresis_rad_s
        self._u_fraction = stabiliser.u_fraction
        self._lag_s = stabiliser.motor_lag_anticipation_s
        self._fx_n = turn.planar_authority_fraction * mixer.fx_max_n
        self._fy_n = turn.planar_authority_fraction * mixer.fy_max_n
        self._drag = turn.yaw_drag_fraction * yaw_drag_n_m_s(self._vehicle)
        self._max_rate = turn.max_yaw_rate_rad_s
        self._accel_max = turn.yaw_accel_rad_s2
        self._tau = turn.rate_time_constant_s
        self._kp = turn.yaw_kp_n_m_s_per_rad
        self._join_accel = min(params.transfer.yaw_accel_rad_s2, turn.yaw_accel_rad_s2)
        self._tail_damp = turn.tail_balance == "damp"
        self._tail_kd = turn.tail_kd_n_s_per_rad
        self._balance_limit_n = balancing.output_limit_n
        self._deflected = turn.deflected_yaw_norm
        self._opposing_n_m = turn.opposing_torque_fraction * mixer.mz_max_n_m

    def enter(self, entry: EntryState) -> str | None:
        surge, sway, _, _ = entry.sticks
        self._pid.seed(surge, sway, entry.pitch_rad, entry.roll_rad, entry.pitch_rate_rad_s,
                       entry.roll_rate_rad_s, entry.feedback_fx_n, entry.feedback_fy_n)
        self._bang.reset()
        self._rate_mean = (entry.pitch_rate_rad_s, entry.roll_rate_rad_s)
        # From another mode: continue its turn. From neutral motors (sticks centred, nothing
        # delivered): start at rest, so the stick map keeps depending on the sticks alone and the
        # windows' feedback stops a residual rotation, as at any other time.
        self._r_ref = 0.0 if entry.from_neutral else entry.yaw_rate_rad_s
        self._accel = 0.0
        self._joining_yaw = entry.sticks[3]
        # The shapers start as if the current sticks had always been held (no step at entry).
        self._shapers[0].reset(surge)
        self._shapers[1].reset(sway)
        self._shapers[2].reset(self._rate_request(entry.sticks[3]))
        return None

    def _rate_request(self, yaw_norm: float) -> float:
        """The stick-to-rate curve (expo): fine near centre, max_yaw_rate at full stick."""
        return self._max_rate * ((1.0 - self._expo) * yaw_norm + self._expo * yaw_norm ** 3)

    def exit(self) -> None:
        self._bang.reset()
        self._joining_yaw = None

    def integrators(self) -> dict[str, float]:
        return {
            "pitch": self._pid.pitch.integral,
            "roll": self._pid.roll.integral,
            "rate_reference": self._r_ref,
        }

    def _stick_map_mz(self, yaw_norm: float, r_cmd: float, dt: float) -> float:
        """Advance the rate reference towards `r_cmd` (the shaped request) and return the
        map's torque (sticks only, no state)."""
        if dt > 0.0:
            limit = self._accel_max
            if self._joining_yaw is not None:
                # After `enter`: join the stick's rate gently, until reached or the stick moves
                # (then it is the pilot's own change, at the map's own limit).
                if abs(r_cmd - self._r_ref) < JOINED_RAD_S or abs(
                        yaw_norm - self._joining_yaw) > JOIN_STICK_MOVE_NORM:
                    self._joining_yaw = None
                else:
                    limit = self._join_accel
            want = (r_cmd - self._r_ref) / max(self._tau, dt)
            accel = max(-limit, min(limit, want))
            if self._joining_yaw is not None and accel * self._r_ref < 0.0:
                # Slowing the turn it took over: no faster than the yaw drag alone slows it, so
                # the join never pushes against the turn (the map's torque keeps its sign).
                coast = self._drag * abs(self._r_ref) / self._iz
                accel = max(-coast, min(coast, accel))
            sign = self._stick_sign(yaw_norm)
            if sign:
                # A held stick: the map's torque stays within the opposing floor.
                floor = -(self._opposing_n_m + sign * self._drag * self._r_ref) / self._iz
                accel = sign * max(sign * accel, floor)
            self._r_ref += accel * dt
            self._accel = accel
        return self._iz * self._accel + self._drag * self._r_ref

    def _stick_sign(self, yaw_norm: float) -> float:
        """+1/-1 for a clearly deflected yaw stick, 0 otherwise."""
        if abs(yaw_norm) <= self._deflected:
            return 0.0
        return 1.0 if yaw_norm > 0.0 else -1.0

    def _within_floor(self, yaw_norm: float, mz_n_m: float) -> float:
        """`mz_n_m` limited to at most the opposing floor against a deflected stick."""
        sign = self._stick_sign(yaw_norm)
        if sign and sign * mz_n_m < -self._opposing_n_m:
            return -sign * self._opposing_n_m
        return mz_n_m

    def _track_rate_means(self, ctx: LawContext) -> None:
        if ctx.dt_s <= 0.0:
            return
        a = min(1.0, ctx.dt_s / self._rate_mean_tc_s)
        q, p = self._rate_mean
        self._rate_mean = (q + a * (ctx.pitch_rate_rad_s - q), p + a * (ctx.roll_rate_rad_s - p))

    def _tail_damping(self, ctx: LawContext) -> tuple[float, float]:
        """(dfx, dfy) of the tail's damper: -Kd on the swing's pitch rate, +Kd on its roll rate
        (the balancing PID's signs), within the PID's output limit."""
        lim = self._balance_limit_n
        dfx = -self._tail_kd * (ctx.pitch_rate_rad_s - self._rate_mean[0])
        dfy = self._tail_kd * (ctx.roll_rate_rad_s - self._rate_mean[1])
        return max(-lim, min(lim, dfx)), max(-lim, min(lim, dfy))

    def demand(self, ctx: LawContext) -> Demand:
        w = ctx.window
        self._track_rate_means(ctx)
        surge, sway, _, yaw = ctx.sticks
        r_cmd = self._rate_request(yaw)
        if self._shaping:
            shaped_surge = self._shapers[0].update(ctx.t_s, surge)
            shaped_sway = self._shapers[1].update(ctx.t_s, sway)
            r_cmd = self._shapers[2].update(ctx.t_s, r_cmd)
        else:
            shaped_surge, shaped_sway = surge, sway
        mz_map = self._stick_map_mz(yaw, r_cmd, ctx.dt_s)
        fx_map, fy_map = shaped_surge * self._fx_n, shaped_sway * self._fy_n
        if w.phase is WindowPhase.IDLE:
            self._bang.reset()
            bal = self._pid.idle_output(shaped_surge, shaped_sway, ctx.pitch_rad, ctx.roll_rad)
            return Demand(
                fx_map,
                fy_map,
                ctx.fz_n,
                self._within_floor(yaw, mz_map),
                bal.pitch_target_rad,
                bal.pitch_error_rad,
                rate_setpoint_rad_s=self._r_ref,
            )
        fade = w.fade
        if w.in_tail and self._tail_damp:
            # Sticks centred: damp the swing about wherever the vehicle balances, hold nothing.
            self._pid.reset()
            bal = self._pid.idle_output(shaped_surge, shaped_sway, ctx.pitch_rad, ctx.roll_rad)
            tail_fx, tail_fy = self._tail_damping(ctx)
            dfx, dfy = fade * tail_fx, fade * tail_fy
        else:
            bal = windowed_balance(self._pid, ctx, w, shaped_surge, shaped_sway)
            dfx, dfy = fade * bal.delta_fx_n, fade * bal.delta_fy_n
        fx, fy = fx_map + dfx, fy_map + dfy
        stab = 0.0
        if w.phase is WindowPhase.BALANCING:
            self._bang.reset()
            feedback = self._kp * (self._r_ref - ctx.yaw_rate_rad_s)
        elif w.stabilising_active:
            u = self._u_fraction * self._mixer.yaw_authority_n_m(fx, fy)
            # The rate the lagging motors will still add beyond what the map's torque sustains.
            pending = (ctx.lagging_mz_n_m - mz_map) * self._lag_s / self._iz
            stab = self._bang.update(ctx.yaw_rate_rad_s - self._r_ref, pending, u)
            feedback = stab
        else:
            self._bang.reset()
            feedback = 0.0
        auto_mz = fade * feedback
        stab_mz = fade * stab
        limited = self._within_floor(yaw, mz_map + auto_mz)
        if limited != mz_map + auto_mz:
            # The cut is the feedback's (the map alone keeps within the floor but for a step
            # whose stick changed sign at dt = 0, which is cut too).
            kept = (limited - mz_map) / auto_mz if auto_mz else 0.0
            stab_mz *= max(0.0, kept)
            auto_mz = limited - mz_map
        return Demand(
            fx_n=fx,
            fy_n=fy,
            fz_n=ctx.fz_n,
            mz_n_m=mz_map + auto_mz,
            pitch_target_rad=bal.pitch_target_rad,
            pitch_error_rad=bal.pitch_error_rad,
            balance_force_n=dfx,
            stabiliser_torque_n_m=stab_mz,
            stabiliser_active=self._bang.active and w.phase is WindowPhase.STABILISING,
            automatic_mz_n_m=auto_mz,
            automatic_fx_n=dfx,
            automatic_fy_n=dfy,
            rate_setpoint_rad_s=self._r_ref,
        )


LAW = AssistTurnLaw
