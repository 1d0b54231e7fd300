"""The hybrid controller: modes, preemptive windows, balancing, stabilising and mixing in one step.

`HybridController.step` is called once per IMU sample with the sample's own time stamp, and may be
called again at once with the same time stamp when a pilot command event arrives (dt = 0 then:
nothing is integrated, the new command takes effect). Pure: no zenoh, rerun, clock or environment.

Per mode (DISARMED and FAILSAFE hold every motor neutral):
- MANUAL: sticks straight to the mixer at full authority (surge -> Fx, sway -> Fy, yaw -> Mz).
- ASSIST (the paper): a command event opens a window. BALANCING: the pitch PID works around the
  commanded force and the stick's yaw torque is mixed after the translation. STABILISING: the
  bang-bang stabiliser owns yaw with u = what the mixer has left; the pitch PID continues if
  `pid_in_stabilising_phase`. IDLE: sticks straight, as MANUAL. The stabiliser is never
  commanded outside the STABILISING phase (its torque, lagging in the motors, still arrives after
  it: `stabiliser_release_before_end_s` can stop it early). A surge (sway) event resets the
  pitch (roll) integrator; yaw and heave events do not.
- ASSIST_RATE (a variant, `rate_assist.py`): ASSIST with the yaw stick as a turn-rate request
  r_cmd inside the window: BALANCING drives omega_z towards r_cmd (torque clamped to the stick's),
  STABILISING's bang-bang regulates omega_z - r_cmd; IDLE as ASSIST.
- CONTINUOUS: the always-on conventional stabiliser of `continuous.py`.
Heave drives the vertical thrusters in every flight mode and phase.

IMU loss (the service's API): while no valid IMU sample arrives the service's watchdog calls
`imu_lost` on its own clock estimate instead of `step`; the mode machine goes FAILSAFE
(IMU_LOST), the motors are neutral and a status is still produced. Recovery follows the
pilot-loss rule (an IMU sample again, then a fresh pilot command with the sticks centred resumes
the previous flight mode; `failsafe_disarm_s` in FAILSAFE disarms). `reset_time_base` tells the
controller that the next sample's stamp is on a new clock (a driver restart).

Gaps are never integrated. The first step after `imu_lost`, after `reset_time_base`, or after an
undeclared gap longer than `max_step_dt_s` uses dt = 0: the PIDs integrate nothing, and the
attitude filter re-seeds from the sample's own attitude (or accelerometer tilt) instead of
propagating a stale gyro over the gap. Resetting rather than clamping dt because nothing measured
spans the gap: any dt > 0 would integrate a rate that was never observed. After `imu_lost` and
`reset_time_base` the laws' state (integrators, stabiliser, windows, motor-lag model) restarts
too: the motors were neutral (or the vehicle restarted), so the old state describes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from schemas.common import FailsafeState, Mode, WindowPhase
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.attitude import AttitudeEstimator
from services.controller.balancing import BalanceOutput, BalancingController
from services.controller.continuous import ContinuousController
from services.controller.events import CommandEventDetector, Sticks, sticks_active
from services.controller.mixer import Mixer, MixResult
from services.controller.modes import ModeMachine
from services.controller.params import ControllerParams
from services.controller.rate_assist import balancing_yaw_torque_n_m, rate_command_rad_s
from services.controller.stabiliser import BangBangStabiliser, YawLagModel
from services.controller.windows import WindowScheduler

Throttle6 = tuple[float, float, float, float, float, float]
NEUTRAL_THROTTLE: Throttle6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_TIME_EPS_S = 1e-9


@dataclass(slots=True)
class ControllerStep:
    """Everything one control step produced: the motor outputs and the status to publish."""

    armed: bool
    throttle_norm: Throttle6
    mode: Mode
    window_phase: WindowPhase
    time_in_window_s: float
    window_count: int
    command_surge_norm: float
    command_yaw_norm: float
    pitch_rad: float
    pitch_target_rad: float
    pitch_error_rad: float
    omega_z_rad_s: float
    omega_y_rad_s: float
    stabiliser_torque_n_m: float
    stabiliser_u_n_m: float
    balance_force_n: float
    saturated: bool
    failsafe: FailsafeState
    # Diagnostics beyond ControllerStatus (for experiments and tests).
    roll_rad: float = 0.0
    command_event: bool = False
    stabiliser_active: bool = False
    demand_fx_n: float = 0.0
    demand_fy_n: float = 0.0
    demand_fz_n: float = 0.0
    demand_mz_n_m: float = 0.0
    delivered_mz_n_m: float = 0.0
    yaw_authority_n_m: float = 0.0
    dt_s: float = field(default=0.0, compare=False)
    """The interval this step integrated over, s (0 after a gap, a new time base or `imu_lost`)."""

    def status_fields(self) -> dict[str, Any]:
        """The ControllerStatus fields except header, throttle_norm, pilot_age_s, step_latency_s."""
        return {name: getattr(self, name) for name in STATUS_FIELDS}


STATUS_FIELDS: tuple[str, ...] = (
    "mode",
    "armed",
    "window_phase",
    "time_in_window_s",
    "window_count",
    "command_surge_norm",
    "command_yaw_norm",
    "pitch_rad",
    "pitch_target_rad",
    "pitch_error_rad",
    "omega_z_rad_s",
    "omega_y_rad_s",
    "stabiliser_torque_n_m",
    "stabiliser_u_n_m",
    "balance_force_n",
    "saturated",
    "failsafe",
)


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class HybridController:
    """The controller of one blimp; holds all state between steps."""

    def __init__(
        self, vehicle: VehicleParams, params: ControllerParams, initial_mode: Mode = Mode.ASSIST
    ) -> None:
        self._vehicle = vehicle
        self._mixer = Mixer(vehicle)
        # The CG lies on the body z axis, so Iz about the CG is Iz about the CB. Only the
        # stabiliser's lag anticipation uses it (torque still in the motors -> rate to come).
        self._iz_kg_m2 = vehicle.inertia_cg_kg_m2[2]
        self._modes = ModeMachine(initial_mode)
        self._events = CommandEventDetector()
        self._windows = WindowScheduler(params.window_s, params.balancing_s)
        self._balance = BalancingController(0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
        self._continuous = ContinuousController(0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self._stabiliser = BangBangStabiliser(0.0, 0.0)
        self._lag = YawLagModel(params.motor_lag_anticipation_s)
        self._attitude = AttitudeEstimator(
            params.attitude_filter_time_constant_s, params.tilt_filter_time_constant_s
        )
        self._params = params
        self._apply(params)
        self._last_t_s: float | None = None
        self._gap = False
        """The next step follows `imu_lost` or `reset_time_base`: integrate nothing, re-seed."""
        self._last_mz_cmd_n_m = 0.0
        self._sat_sign_x = 0.0
        self._sat_sign_y = 0.0

    @property
    def params(self) -> ControllerParams:
        return self._params

    @property
    def vehicle(self) -> VehicleParams:
        return self._vehicle

    @property
    def mixer(self) -> Mixer:
        return self._mixer

    @property
    def mode(self) -> Mode:
        return self._modes.mode

    def is_command_event(self, previous: PilotCommand, current: PilotCommand) -> bool:
        """Whether `current` should be acted on at once rather than at the next IMU sample.

        True for a button or mode-request change, or a stick moving more than the event
        threshold from the command that opened the window (or from `previous`). No state
        changes: the step itself decides (with debounce) whether a window opens.
        """
        if (
            current.arm != previous.arm
            or current.disarm != previous.disarm
            or current.mode_request != previous.mode_request
        ):
            return True
        thr = self._events.threshold_norm
        ref = self._events.reference
        cur = (current.surge_norm, current.sway_norm, current.heave_norm, current.yaw_norm)
        prev = (previous.surge_norm, previous.sway_norm, previous.heave_norm, previous.yaw_norm)
        return any(
            abs(c - r) > thr or abs(c - p) > thr for c, r, p in zip(cur, ref, prev, strict=True)
        )

    def set_params(self, params: ControllerParams) -> None:
        """Run-time update: takes effect at the next step; integrators restart from zero."""
        self._params = params
        self._apply(params)
        self._balance.reset()
        self._continuous.reset()

    def _apply(self, p: ControllerParams) -> None:
        m = self._modes
        m.pilot_timeout_s = p.pilot_timeout_s
        m.failsafe_disarm_s = p.failsafe_disarm_s
        m.neutral_tolerance_norm = p.neutral_tolerance_norm
        self._events.threshold_norm = p.event_threshold_norm
        self._events.debounce_s = p.event_debounce_s
        self._windows.set_timing(p.window_s, p.balancing_s)
        for pid in (self._balance.pitch, self._balance.roll):
            pid.kp, pid.ki, pid.kd = (
                p.pitch_kp_n_per_rad,
                p.pitch_ki_n_per_rad_s,
                p.pitch_kd_n_s_per_rad,
            )
            pid.integrator_limit, pid.output_limit = (
                p.pitch_integrator_limit_n,
                p.pitch_output_limit_n,
            )
        self._balance.theta0_per_surge_rad = p.theta0_per_surge_rad
        cb = self._continuous.balancing
        for pid in (cb.pitch, cb.roll):
            pid.kp = p.continuous_pitch_kp_n_per_rad
            pid.ki = p.continuous_pitch_ki_n_per_rad_s
            pid.kd = p.continuous_pitch_kd_n_s_per_rad
            pid.integrator_limit, pid.output_limit = (
                p.pitch_integrator_limit_n,
                p.pitch_output_limit_n,
            )
        cb.theta0_per_surge_rad = p.theta0_per_surge_rad
        yr = self._continuous.yaw_rate
        yr.kp, yr.ki = p.continuous_yaw_rate_kp_n_m_s_per_rad, p.continuous_yaw_rate_ki_n_m_per_rad
        self._continuous.max_yaw_rate_rad_s = p.continuous_max_yaw_rate_rad_s
        self._stabiliser.deadband_rad_s = p.stabiliser_deadband_rad_s
        self._stabiliser.hysteresis_rad_s = p.stabiliser_hysteresis_rad_s
        self._lag.tau_s = p.motor_lag_anticipation_s
        self._attitude.fused_time_constant_s = p.attitude_filter_time_constant_s
        self._attitude.accel_time_constant_s = p.tilt_filter_time_constant_s
        # Hot-path copies.
        self._u_fraction = p.stabiliser_u_fraction
        self._pid_in_stab = p.pid_in_stabilising_phase
        self._heave_gain = p.heave_gain
        self._descent_comp_n = p.descent_compensation_n
        self._anticipate = p.motor_lag_anticipation_s > 0.0
        self._fx_assist_n = p.planar_authority_fraction * self._mixer.fx_max_n
        self._fy_assist_n = p.planar_authority_fraction * self._mixer.fy_max_n
        self._rate_max_rad_s = p.assist_rate_max_yaw_rate_rad_s
        self._rate_kp = p.assist_rate_yaw_kp_n_m_s_per_rad
        # The bang-bang stops this long before the stabilising phase ends (0: at its end).
        self._release_early = p.stabiliser_release_before_end_s > 0.0
        self._release_at_s = p.window_s - p.stabiliser_release_before_end_s

    def reset_time_base(self) -> None:
        """The next sample's stamp is on a new clock (e.g. the driver restarted from t = 0).

        The next `step` integrates nothing (dt = 0), re-seeds the attitude filter and restarts
        the laws' state and the windows; the mode machine keeps its mode, and its FAILSAFE timer
        continues without counting the jump. Call it before stepping the first sample of the
        new time base.
        """
        self._gap = True
        self._last_t_s = None
        self._modes.reset_time_base()

    def imu_lost(
        self, t_s: float, pilot: PilotCommand | None, pilot_age_s: float | None
    ) -> ControllerStep:
        """A step without an IMU sample: FAILSAFE (IMU_LOST), motors neutral, a status to publish.

        The service's watchdog calls this, instead of `step`, while no valid IMU sample has
        arrived for its timeout, at its own estimate `t_s` of the vehicle clock (e.g. the last
        stamp plus the monotonic time since), with the latest pilot command and its age. An armed
        vehicle goes FAILSAFE; a disarmed one cannot arm; after `failsafe_disarm_s` it disarms.
        Measurements in the result are zero (nothing was measured). The next `step` (the IMU is
        back) integrates nothing over the gap.
        """
        self._gap = True
        ms = self._modes.update(t_s, pilot, pilot_age_s, imu_ok=False)
        if ms.changed:
            self._reset_laws()
        self._last_mz_cmd_n_m = 0.0
        return self._neutral_step(ms, 0.0, 0.0, 0.0, 0.0, 0.0)

    def _reset_laws(self) -> None:
        self._balance.reset()
        self._continuous.reset()
        self._stabiliser.reset()
        self._events.reset()
        self._windows.reset()
        self._sat_sign_x = self._sat_sign_y = 0.0

    def _neutral_step(
        self, ms: Any, roll: float, pitch: float, q_rate: float, r_rate: float, dt: float
    ) -> ControllerStep:
        return ControllerStep(
            armed=False,
            throttle_norm=NEUTRAL_THROTTLE,
            mode=ms.mode,
            window_phase=WindowPhase.IDLE,
            time_in_window_s=0.0,
            window_count=self._windows.window_count,
            command_surge_norm=0.0,
            command_yaw_norm=0.0,
            pitch_rad=pitch,
            pitch_target_rad=0.0,
            pitch_error_rad=pitch,
            omega_z_rad_s=r_rate,
            omega_y_rad_s=q_rate,
            stabiliser_torque_n_m=0.0,
            stabiliser_u_n_m=0.0,
            balance_force_n=0.0,
            saturated=False,
            failsafe=ms.failsafe,
            roll_rad=roll,
            dt_s=dt,
        )

    def _advance_time(self, t_s: float) -> float:
        """The interval to integrate over at sample time `t_s` (0 for any gap; see the module)."""
        last = self._last_t_s
        if self._gap:
            # After imu_lost / reset_time_base: start afresh from this sample.
            self._gap = False
            self._last_t_s = t_s
            self._attitude.reset()
            self._lag.reset()
            self._reset_laws()
            return 0.0
        if last is None:
            self._last_t_s = t_s
            return 0.0
        if t_s <= last:
            return 0.0  # a repeated (event) step or an out-of-order stamp: nothing to integrate
        dt = t_s - last
        self._last_t_s = t_s
        # The motors held the previous command over the interval just ended (exact for any dt).
        self._lag.update(self._last_mz_cmd_n_m, dt)
        if dt > self._params.max_step_dt_s:
            self._attitude.reset()  # re-seed from this sample rather than integrate the gap
            return 0.0
        return dt

    def step(
        self,
        t_s: float,
        imu: ImuSample,
        pilot: PilotCommand | None,
        pilot_age_s: float | None,
    ) -> ControllerStep:
        """One control step at IMU sample time `t_s` with the latest pilot command and its age.

        `imu` must be a valid sample (the service validates); its arrival also ends an IMU loss.
        """
        dt = self._advance_time(t_s)
        roll, pitch = self._attitude.update(imu, dt)
        gyro = imu.gyro_rad_s
        p_rate, q_rate, r_rate = gyro[0], gyro[1], gyro[2]

        ms = self._modes.update(t_s, pilot, pilot_age_s)
        if ms.changed:
            self._reset_laws()

        if not ms.armed or pilot is None:
            self._last_mz_cmd_n_m = 0.0
            return self._neutral_step(ms, roll, pitch, q_rate, r_rate, dt)

        surge, sway, heave, yaw = (
            pilot.surge_norm,
            pilot.sway_norm,
            pilot.heave_norm,
            pilot.yaw_norm,
        )
        mixer = self._mixer
        fz = -heave * self._heave_gain * (mixer.fz_up_max_n if heave > 0.0 else mixer.fz_down_max_n)
        fz -= self._descent_comp_n * abs(surge)
        mode = ms.mode
        phase = WindowPhase.IDLE
        time_in_window = 0.0
        event = False
        stab_torque = 0.0
        ref: Sticks = (surge, sway, heave, yaw)  # outside ASSIST: the current sticks
        bal: BalanceOutput

        if mode is Mode.ASSIST or mode is Mode.ASSIST_RATE:
            rate_mode = mode is Mode.ASSIST_RATE
            r_cmd = rate_command_rad_s(yaw, self._rate_max_rad_s) if rate_mode else 0.0
            sticks = (surge, sway, heave, yaw)
            prev_ref = self._events.reference
            event = self._events.update(t_s, sticks, forced=ms.changed)
            if event and not ms.changed:  # a mode change has reset both integrators already
                # A new surge (sway) command: new pitch (roll) target, fresh integrator. A yaw or
                # heave event keeps the integrators: their targets did not move.
                thr = self._events.threshold_norm
                if abs(surge - prev_ref[0]) > thr:
                    self._balance.pitch.reset()
                if abs(sway - prev_ref[1]) > thr:
                    self._balance.roll.reset()
            ws = self._windows.update(t_s, event, sticks_active(sticks))
            phase = ws.phase
            time_in_window = ws.time_in_window_s
            ref = self._events.reference
            if phase is WindowPhase.IDLE:
                self._stabiliser.reset()
                bal = self._balance.idle_output(surge, sway, pitch, roll)
                fx, fy, mz = surge * mixer.fx_max_n, sway * mixer.fy_max_n, yaw * mixer.mz_max_n_m
            else:
                if phase is WindowPhase.BALANCING or self._pid_in_stab:
                    bal = self._balance.update(
                        surge,
                        sway,
                        pitch,
                        roll,
                        q_rate,
                        p_rate,
                        dt,
                        self._sat_sign_x,
                        self._sat_sign_y,
                    )
                else:
                    bal = self._balance.idle_output(surge, sway, pitch, roll)
                fx = surge * self._fx_assist_n + bal.delta_fx_n
                fy = sway * self._fy_assist_n + bal.delta_fy_n
                if phase is WindowPhase.BALANCING:
                    self._stabiliser.reset()
                    mz = yaw * mixer.mz_max_n_m
                    if rate_mode:
                        mz = balancing_yaw_torque_n_m(
                            r_rate, r_cmd, yaw, mixer.mz_max_n_m, self._rate_kp
                        )
                elif self._release_early and time_in_window + _TIME_EPS_S >= self._release_at_s:
                    # Released early (stabiliser_release_before_end_s): the lagging motors
                    # deliver the rest of the push before the phase ends.
                    self._stabiliser.reset()
                    mz = 0.0
                else:
                    u = self._u_fraction * mixer.yaw_authority_n_m(fx, fy)
                    pending = (
                        self._lag.pending_rate_rad_s(self._iz_kg_m2) if self._anticipate else 0.0
                    )
                    stab_torque = self._stabiliser.update(r_rate - r_cmd, pending, u)
                    mz = stab_torque
        elif mode is Mode.CONTINUOUS:
            bal = self._continuous.update_balance(
                surge, sway, pitch, roll, q_rate, p_rate, dt, self._sat_sign_x, self._sat_sign_y
            )
            fx = surge * self._fx_assist_n + bal.delta_fx_n
            fy = sway * self._fy_assist_n + bal.delta_fy_n
            _, mz = self._continuous.update_yaw(yaw, r_rate, mixer.yaw_authority_n_m(fx, fy), dt)
        else:  # MANUAL
            bal = self._balance.idle_output(surge, sway, pitch, roll)
            fx, fy, mz = surge * mixer.fx_max_n, sway * mixer.fy_max_n, yaw * mixer.mz_max_n_m

        mix: MixResult = mixer.mix(fx, fy, fz, mz)
        if mix.saturated_translation:
            # Freeze only the axis that caused the saturation: the one whose demand, as a share
            # of its own full authority, is the larger (both when equal, or when each alone
            # exceeds its authority). A small correction on the other axis keeps integrating.
            rx = abs(fx) / mixer.fx_max_n
            ry = abs(fy) / mixer.fy_max_n
            self._sat_sign_x = _sign(fx) if (rx >= ry or rx >= 1.0) else 0.0
            self._sat_sign_y = _sign(fy) if (ry >= rx or ry >= 1.0) else 0.0
        else:
            self._sat_sign_x = self._sat_sign_y = 0.0
        self._last_mz_cmd_n_m = mix.mz_n_m
        if stab_torque != 0.0:
            stab_torque = mix.mz_n_m  # what the mixer actually delivered of it

        return ControllerStep(
            armed=True,
            throttle_norm=mix.throttle_norm,
            mode=mode,
            window_phase=phase,
            time_in_window_s=time_in_window,
            window_count=self._windows.window_count,
            command_surge_norm=ref[0],
            command_yaw_norm=ref[3],
            pitch_rad=pitch,
            pitch_target_rad=bal.pitch_target_rad,
            pitch_error_rad=bal.pitch_error_rad,
            omega_z_rad_s=r_rate,
            omega_y_rad_s=q_rate,
            stabiliser_torque_n_m=stab_torque,
            stabiliser_u_n_m=self._u_fraction * mix.yaw_authority_n_m,
            balance_force_n=bal.delta_fx_n,
            saturated=mix.saturated,
            failsafe=ms.failsafe,
            roll_rad=roll,
            command_event=event,
            stabiliser_active=self._stabiliser.active and phase is WindowPhase.STABILISING,
            demand_fx_n=fx,
            demand_fy_n=fy,
            demand_fz_n=fz,
            demand_mz_n_m=mz,
            delivered_mz_n_m=mix.mz_n_m,
            yaw_authority_n_m=mix.yaw_authority_n_m,
            dt_s=dt,
        )
