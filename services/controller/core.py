"""The controller core: attitude -> vehicle state -> interaction window -> flight law -> mixer.

`HybridController.step` is called once per IMU sample with the sample's own time stamp, and may be
called again at once with the same time stamp when a pilot command event arrives (dt = 0 then:
nothing is integrated, the new command takes effect). Pure: no zenoh, rerun, clock or environment.

What the sticks mean in each flight mode is the flight law's (services/controller/laws/); the
window (event detection, scheduler, per-phase policy) is `InteractionWindow`; the vehicle state
(arming, flight mode, failsafe) is `ModeMachine`. Disarmed, and armed in failsafe, every motor
is neutral. Heave drives the vertical thrusters in every flight mode and phase.

Mode lifecycle: when a flight mode takes over (arming, a switch, a failsafe recovery) the core
calls its `enter` with the measured state and what the motors were getting, so it continues
from there (bumpless); the mode it leaves gets `exit`. A live parameter set calls `configure` on
every mode (gains change, state is kept). A mode may refuse `enter`: the previous one keeps
flying (from neutral: the vehicle disarms), and the step reports why.

Internal faults: a law or mixer that raises, or a demand or throttle that is non-finite or out
of bounds, makes that step's command neutral, puts the vehicle in failsafe INTERNAL at once and
is counted (`internal_faults`); nothing escapes to the caller.

Stops: `stop` (any ground station's StopCommand, whoever holds the vehicle) disarms at once and
returns a neutral step to publish at the stop's arrival.

IMU loss (the service's API): while no valid IMU sample arrives the service's watchdog calls
`imu_lost` on its own clock estimate instead of `step`; an armed vehicle goes into failsafe
(IMU_LOST), the motors are neutral and a status is still produced. Recovery follows the
pilot-loss rule (an IMU sample again, then a fresh pilot command with the sticks centred resumes
the previous flight mode; `failsafe_disarm_s` in FAILSAFE disarms). `reset_time_base` tells the
controller that the next sample's stamp is on a new clock (a driver restart).

Gaps are never integrated. The first step after `imu_lost`, after `reset_time_base`, or after an
undeclared gap longer than `safety.max_step_dt_s` uses dt = 0: the PIDs integrate nothing, and
the attitude filter re-seeds from the sample's own attitude (or accelerometer tilt) instead of
propagating a stale gyro over the gap. Resetting rather than clamping dt because nothing measured
spans the gap: any dt > 0 would integrate a rate that was never observed. After `imu_lost` and
`reset_time_base` the windows and the motor-lag model restart too, and the flight mode is
entered afresh at the recovery (the motors were neutral, so the old state describes nothing).

Which law flies which mode is `services/controller/law_table.py`; what a step returns is
`ControllerStep` (`services/controller/step.py`).
"""

from __future__ import annotations

import math
from dataclasses import replace

from schemas.common import ArmingState, FailsafeState, Mode, WindowPhase
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from schemas.stop import StopAction
from services.common.vehicle import VehicleParams
from services.controller.attitude import AttitudeEstimator
from services.controller.interaction import IDLE_STATE, InteractionWindow
from services.controller.law_table import LAW_SECTIONS, build_law
from services.controller.laws import Demand, EntryState, FlightMode, LawContext
from services.controller.mixer import Mixer
from services.controller.modes import DEFAULT_FLIGHT_MODE, ModeMachine, ModeState
from services.controller.params import ControllerParams
from services.controller.presets import active_preset
from services.controller.stabiliser import YawLagModel
from services.controller.step import NEUTRAL_THROTTLE, STATUS_FIELDS, ControllerStep, Throttle6

__all__ = [  # the step's types and the law table live beside this module; found here too
    "LAW_SECTIONS", "NEUTRAL_THROTTLE", "STATUS_FIELDS", "ControllerStep", "HybridController",
    "Throttle6", "build_law",
]


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


DEMAND_BOUND_FACTOR = 1.0e4
"""A law's demand beyond this many times the mixer's full authority on an axis is a fault, not a
saturation. Laws may ask for more than the authority (feedback gain x a fast measured rate: up
to ~500x with the largest gains the parameters allow at 3 rad/s), which the mixer saturates;
10^4 x is a numerical blow-up, never a command."""


class InternalFault(ValueError):
    """A value between the law and the mixer that must not reach a motor."""


def _check_demand(d: Demand, mixer: Mixer) -> None:
    for name, value, full in (("fx_n", d.fx_n, mixer.fx_max_n), ("fy_n", d.fy_n, mixer.fy_max_n),
                              ("fz_n", d.fz_n, max(mixer.fz_up_max_n, mixer.fz_down_max_n)),
                              ("mz_n_m", d.mz_n_m, mixer.mz_max_n_m)):
        if not math.isfinite(value) or abs(value) > DEMAND_BOUND_FACTOR * full:
            raise InternalFault(f"demand {name} = {value!r} (full authority {full:.4g})")
    for name in ("pitch_target_rad", "pitch_error_rad", "balance_force_n",
                 "stabiliser_torque_n_m", "automatic_mz_n_m", "automatic_fx_n",
                 "automatic_fy_n", "rate_setpoint_rad_s"):
        if not math.isfinite(getattr(d, name)):
            raise InternalFault(f"{name} = {getattr(d, name)!r}")


def _check_throttle(throttle: tuple[float, ...]) -> None:
    for i, value in enumerate(throttle):
        lo = 0.0 if i < 4 else -1.0
        if not (math.isfinite(value) and lo <= value <= 1.0):
            raise InternalFault(f"throttle[{i}] = {value!r}")


class HybridController:
    """The controller of one blimp; holds all state between steps."""

    def __init__(
        self,
        vehicle: VehicleParams,
        params: ControllerParams,
        initial_mode: Mode = DEFAULT_FLIGHT_MODE,
    ) -> None:
        self._vehicle = vehicle
        self._mixer = Mixer(vehicle)
        # The CG lies on the body z axis, so Iz about the CG is Iz about the CB. Only the
        # stabiliser's lag anticipation uses it (torque still in the motors -> rate to come).
        self._iz_kg_m2 = vehicle.inertia_cg_kg_m2[2]
        self._modes = ModeMachine(initial_mode)
        self._attitude = AttitudeEstimator()
        self._lag = YawLagModel(0.0)
        self._params = params
        self._laws: dict[Mode, FlightMode] = {
            mode: build_law(mode, params, self._mixer, vehicle) for mode in LAW_SECTIONS}
        self._window = InteractionWindow(params.window, params.events)
        self._configure(params, first=True)
        self._last_t_s: float | None = None
        self._gap = False
        """The next step follows `imu_lost` or `reset_time_base`: integrate nothing, re-seed."""
        self._last_mz_cmd_n_m = 0.0
        self._sat_sign_x = 0.0
        self._sat_sign_y = 0.0
        self._delivered = (0.0, 0.0, 0.0)
        """(Fx, Fy, Mz) the mixer delivered at the last step (zeros when neutral)."""
        self._feedback = (0.0, 0.0)
        self._measured = (0.0, 0.0, 0.0, 0.0, 0.0)
        """(roll, pitch, p, q, r) of the last sample, for a step without one (a stop)."""
        self._blend: tuple[float, float, float] | None = None
        """(entry time, feedback Fx, Fy) of the previous mode while the new one blends in."""
        self._last_stop: str | None = None
        self._internal_faults = 0
        self._last_fault: str | None = None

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
    def flight_mode(self) -> Mode:
        return self._modes.flight_mode

    @property
    def arming(self) -> ArmingState:
        return self._modes.arming

    @property
    def motors_live(self) -> bool:
        return self._modes.motors_live

    @property
    def terminated(self) -> bool:
        return self._modes.terminated

    @property
    def internal_faults(self) -> int:
        return self._internal_faults

    @property
    def last_fault(self) -> str | None:
        """What the last internal fault was (for the service's log)."""
        return self._last_fault

    def law(self, mode: Mode) -> FlightMode:
        """The flight law that flies `mode` (for diagnostics: `law(m).integrators()`)."""
        return self._laws[mode]

    @property
    def saturation_signs(self) -> tuple[float, float]:
        """Signs of the planar force the mixer could not deliver at the last step (anti-windup)."""
        return self._sat_sign_x, self._sat_sign_y

    def is_command_event(self, previous: PilotCommand, current: PilotCommand) -> bool:
        """Whether `current` should be acted on at once rather than at the next IMU sample.

        True for a button or mode-request change, for sticks that the interaction window would
        take as a new command now, or for a stick that moved more than the event threshold since
        `previous` (so the thrust follows a fast move at once, event or not). No state changes:
        the step itself decides whether a window opens.
        """
        if (
            current.arm != previous.arm
            or current.disarm != previous.disarm
            or current.mode_request != previous.mode_request
        ):
            return True
        sticks = (current.surge_norm, current.sway_norm, current.heave_norm, current.yaw_norm)
        before = (previous.surge_norm, previous.sway_norm, previous.heave_norm, previous.yaw_norm)
        thr = self._params.events.threshold_norm
        moved = any(abs(c - p) > thr for c, p in zip(sticks, before, strict=True))
        return moved or self._window.would_fire(sticks)

    def set_params(self, params: ControllerParams) -> None:
        """Run-time update, effective at the next step: every mode is re-configured with its
        state kept (a gain tweak in flight changes what the gain changes, nothing else)."""
        old = self._params
        self._params = params
        self._configure(params)
        if (old.window, old.events) != (params.window, params.events):
            self._window.configure(params.window, params.events)

    def _configure(self, p: ControllerParams, first: bool = False) -> None:
        self._preset = active_preset(p)
        m = self._modes
        m.pilot_timeout_s = p.safety.pilot_timeout_s
        m.failsafe_disarm_s = p.safety.failsafe_disarm_s
        m.neutral_tolerance_norm = p.safety.neutral_tolerance_norm
        self._attitude.fused_time_constant_s = p.attitude.fused_time_constant_s
        self._attitude.accel_time_constant_s = p.attitude.tilt_time_constant_s
        self._lag.tau_s = p.stabiliser.motor_lag_anticipation_s
        if not first:
            for law in self._laws.values():
                law.configure(p)
        self._heave_gain = p.vertical.heave_gain
        self._descent_comp_n = p.vertical.descent_compensation_n

    def reset_time_base(self) -> None:
        """The next sample's stamp is on a new clock (e.g. the driver restarted from t = 0).

        The next `step` integrates nothing (dt = 0), re-seeds the attitude filter and restarts
        the windows; the state machine keeps arming and flight mode, and its failsafe timer
        continues without counting the jump. Call it before stepping the first sample of the
        new time base.
        """
        self._gap = True
        self._last_t_s = None
        self._modes.reset_time_base()

    def imu_lost(
        self, t_s: float, pilot: PilotCommand | None, pilot_age_s: float | None
    ) -> ControllerStep:
        """A step without an IMU sample: failsafe IMU_LOST, motors neutral, a status to publish.

        The service's watchdog calls this, instead of `step`, while no valid IMU sample has
        arrived for its timeout, at its own estimate `t_s` of the vehicle clock (e.g. the last
        stamp plus the monotonic time since), with the latest pilot command and its age. An armed
        vehicle stays armed in failsafe; a disarmed one cannot arm; after `failsafe_disarm_s` it
        disarms. Measurements in the result are zero (nothing was measured). The next `step`
        (the IMU is back) integrates nothing over the gap.
        """
        self._gap = True
        was = self.flight_mode if self._modes.motors_live else None
        ms = self._modes.update(t_s, pilot, pilot_age_s, imu_ok=False)
        self._leave(was, ms)
        return self._neutral_step(ms, 0.0, 0.0, 0.0, 0.0, 0.0)

    def stop(self, action: StopAction, who: str, reason: str) -> ControllerStep:
        """A stop from any ground station: disarmed now, whoever holds the vehicle.

        Returns the neutral step to publish at once (at the last sample's measurements: the
        stop does not wait for the next IMU sample)."""
        was = self.flight_mode if self._modes.motors_live else None
        self._modes.stop(action)
        if was is not None:
            self._laws[was].exit()
        self._window.reset()
        self._last_stop = f"{action.value} by {who}: {reason}"[:120]
        roll, pitch, _, q, r = self._measured
        return self._neutral_step(self._modes_state(), roll, pitch, q, r, 0.0)

    def step(
        self,
        t_s: float,
        imu: ImuSample,
        pilot: PilotCommand | None,
        pilot_age_s: float | None,
    ) -> ControllerStep:
        """One control step at IMU sample time `t_s` with the latest pilot command and its age.

        `imu` must be a valid sample (the service validates); its arrival also ends an IMU loss.
        Never raises for a fault of the law or the mixer: that step is neutral (failsafe
        INTERNAL).
        """
        dt = self._advance_time(t_s)
        roll, pitch = self._attitude.update(imu, dt)
        p_rate, q_rate, r_rate = imu.gyro_rad_s
        self._measured = (roll, pitch, p_rate, q_rate, r_rate)
        was = self.flight_mode if self._modes.motors_live else None
        ms = self._modes.update(t_s, pilot, pilot_age_s)
        self._leave(was, ms)
        if not ms.motors_live or pilot is None:
            return self._neutral_step(ms, roll, pitch, q_rate, r_rate, dt)
        sticks = (pilot.surge_norm, pilot.sway_norm, pilot.heave_norm, pilot.yaw_norm)
        refused = None
        if ms.entered:
            refused = self._enter(ms, sticks)
            if refused is not None:
                ms = self._modes_state()
                if not ms.motors_live:
                    step = self._neutral_step(ms, roll, pitch, q_rate, r_rate, dt)
                    step.refused = refused
                    return step
        try:
            step = self._fly(t_s, dt, ms, sticks, forced=ms.entered or ms.changed)
        except Exception as exc:  # noqa: BLE001 - no fault of a law may reach the IMU handler
            return self._internal_fault(exc, roll, pitch, q_rate, r_rate, dt)
        step.refused = refused
        return step

    def _fly(self, t_s: float, dt: float, ms: ModeState, sticks: tuple[float, float, float, float],
             forced: bool) -> ControllerStep:
        roll, pitch, p_rate, q_rate, r_rate = self._measured
        if not all(math.isfinite(x) for x in self._measured):
            raise InternalFault(f"measured state not finite: {self._measured!r}")
        law = self._laws[ms.flight_mode]
        window = IDLE_STATE
        if law.windowed:
            self._window.set_law_policy(law.release_tail_s, law.tail_fade_s, law.protect_window,
                                        law.hand_back, law.pid_in_stabilising)
            window = self._window.update(t_s, sticks, forced=forced)
        lagging = self._lag.torque_n_m
        ctx = LawContext(
            t_s=t_s,
            dt_s=dt,
            sticks=sticks,
            roll_rad=roll,
            pitch_rad=pitch,
            roll_rate_rad_s=p_rate,
            pitch_rate_rad_s=q_rate,
            yaw_rate_rad_s=r_rate,
            window=window,
            fz_n=self._heave_force_n(sticks[2], sticks[0]),
            saturated_sign_x=self._sat_sign_x,
            saturated_sign_y=self._sat_sign_y,
            pending_yaw_rate_rad_s=self._lag.pending_rate_rad_s(self._iz_kg_m2),
            lagging_mz_n_m=lagging,
        )
        d = self._blended(t_s, law.demand(ctx))
        _check_demand(d, self._mixer)
        mix = self._mixer.mix(d.fx_n, d.fy_n, d.fz_n, d.mz_n_m)
        _check_throttle(mix.throttle_norm)
        for name in ("fx_n", "fy_n", "fz_n", "mz_n_m", "yaw_authority_n_m"):
            if not math.isfinite(getattr(mix, name)):
                raise InternalFault(f"mixer {name} = {getattr(mix, name)!r}")
        self._anti_windup(d, mix.saturated_translation)
        self._last_mz_cmd_n_m = mix.mz_n_m
        self._delivered = (mix.fx_n, mix.fy_n, mix.mz_n_m)
        self._feedback = (d.automatic_fx_n, d.automatic_fy_n)
        # What the mixer delivered of the stabiliser's torque (the rest of mz is the stick's).
        stab = d.stabiliser_torque_n_m + (mix.mz_n_m - d.mz_n_m) if d.stabiliser_torque_n_m else 0.0
        ref = window.reference if law.windowed else sticks
        return ControllerStep(
            arming=ms.arming,
            param_preset=self._preset,
            flight_mode=ms.flight_mode,
            throttle_norm=mix.throttle_norm,
            window_phase=window.phase,
            time_in_window_s=window.time_in_window_s,
            window_count=self._window.window_count,
            command_surge_norm=ref[0],
            command_yaw_norm=ref[3],
            pitch_rad=pitch,
            pitch_target_rad=d.pitch_target_rad,
            pitch_error_rad=d.pitch_error_rad,
            omega_z_rad_s=r_rate,
            omega_y_rad_s=q_rate,
            stabiliser_torque_n_m=stab,
            stabiliser_u_n_m=self._params.stabiliser.u_fraction * mix.yaw_authority_n_m,
            balance_force_n=d.balance_force_n,
            saturated=mix.saturated,
            failsafe=ms.failsafe,
            stop=self._last_stop,
            internal_faults=self._internal_faults,
            roll_rad=roll,
            command_event=window.event,
            stabiliser_active=d.stabiliser_active,
            demand_fx_n=d.fx_n,
            demand_fy_n=d.fy_n,
            demand_fz_n=d.fz_n,
            demand_mz_n_m=d.mz_n_m,
            delivered_mz_n_m=mix.mz_n_m,
            yaw_authority_n_m=mix.yaw_authority_n_m,
            automatic_fx_n=d.automatic_fx_n,
            automatic_fy_n=d.automatic_fy_n,
            automatic_mz_n_m=d.automatic_mz_n_m,
            rate_setpoint_rad_s=d.rate_setpoint_rad_s,
            in_tail=window.in_tail,
            window_fade=window.fade,
            dt_s=dt,
        )

    # --- the mode lifecycle ------------------------------------------------------------------
    def _blended(self, t_s: float, d: Demand) -> Demand:
        """Within `transfer.feedback_blend_s` of an entry, the planar feedback moves linearly
        from the previous mode's to the new one's (the sticks' part is the new mode's at once)."""
        if self._blend is None:
            return d
        t0, fx0, fy0 = self._blend
        span = self._params.transfer.feedback_blend_s
        now = self._last_t_s if self._last_t_s is not None else t_s  # never an older stamp's
        w = 1.0 if span <= 0.0 else (now - t0) / span
        if w >= 1.0 or now < t0:
            self._blend = None
            return d
        ax = (1.0 - w) * fx0 + w * d.automatic_fx_n
        ay = (1.0 - w) * fy0 + w * d.automatic_fy_n
        return replace(d, fx_n=d.fx_n - d.automatic_fx_n + ax, fy_n=d.fy_n - d.automatic_fy_n + ay,
                       automatic_fx_n=ax, automatic_fy_n=ay,
                       balance_force_n=d.balance_force_n - d.automatic_fx_n + ax)

    def _modes_state(self) -> ModeState:
        m = self._modes
        return ModeState(arming=m.arming, flight_mode=m.flight_mode, failsafe=m.failsafe,
                         changed=True, entered=False, previous_flight_mode=None,
                         pilot_fresh=False)

    def _leave(self, was: Mode | None, ms: ModeState) -> None:
        """The mode that flew until now stops (a disarm, a failsafe): its `exit`. (A switch to
        another mode calls it once the new one has accepted `enter`.)"""
        if was is not None and not ms.motors_live:
            self._laws[was].exit()
        if not ms.motors_live:
            self._window.reset()
            self._sat_sign_x = self._sat_sign_y = 0.0
            self._delivered, self._feedback = (0.0, 0.0, 0.0), (0.0, 0.0)
            self._last_mz_cmd_n_m = 0.0

    def _enter(self, ms: ModeState, sticks: tuple[float, float, float, float]) -> str | None:
        """Enter `ms.flight_mode` from the measured state; the refusal reason, or None."""
        roll, pitch, p_rate, q_rate, r_rate = self._measured
        fx, fy, mz = self._delivered
        entry = EntryState(sticks=sticks, roll_rad=roll, pitch_rad=pitch,
                           roll_rate_rad_s=p_rate, pitch_rate_rad_s=q_rate,
                           yaw_rate_rad_s=r_rate, delivered_fx_n=fx, delivered_fy_n=fy,
                           delivered_mz_n_m=mz, feedback_fx_n=self._feedback[0],
                           feedback_fy_n=self._feedback[1],
                           from_neutral=ms.previous_flight_mode is None)
        try:
            reason = self._laws[ms.flight_mode].enter(entry)
        except Exception as exc:  # noqa: BLE001 - a mode that cannot enter refuses
            reason = f"enter failed: {type(exc).__name__}: {exc}"
        if reason is not None:
            previous = ms.previous_flight_mode
            if previous is None:
                self._modes.stop(StopAction.DISARM)
            else:
                self._modes.refuse_switch(previous)
            return f"{ms.flight_mode.value} refused: {reason}"
        previous = ms.previous_flight_mode
        if previous is not None and previous is not ms.flight_mode:
            self._laws[previous].exit()
        # From another mode its feedback is blended out; from neutral motors (sticks centred,
        # nothing delivered) the new mode's PID starts seeded at zero, with nothing to blend.
        self._blend = None if previous is None else (
            self._last_t_s if self._last_t_s is not None else 0.0,
            self._feedback[0], self._feedback[1])
        # A switch is a button event (a window opens), but no stick axis moved because of it:
        # the event detector starts from the sticks as they are, so integrators stay seeded.
        self._window.reset(reference=sticks)
        return None

    def _internal_fault(self, exc: Exception, roll: float, pitch: float, q_rate: float,
                        r_rate: float, dt: float) -> ControllerStep:
        """This step neutral, failsafe INTERNAL now, counted; the law leaves."""
        self._internal_faults += 1
        self._last_fault = f"{type(exc).__name__}: {exc}"
        was = self.flight_mode
        self._modes.internal_fault()
        self._laws[was].exit()
        ms = self._modes_state()
        self._leave(None, ms)
        step = self._neutral_step(ms, roll, pitch, q_rate, r_rate, dt)
        step.failsafe = FailsafeState.INTERNAL
        return step

    # --- the parts around the law ------------------------------------------------------------
    def _heave_force_n(self, heave: float, surge: float) -> float:
        mixer = self._mixer
        fz = -heave * self._heave_gain * (mixer.fz_up_max_n if heave > 0.0 else mixer.fz_down_max_n)
        return fz - self._descent_comp_n * abs(surge)

    def _anti_windup(self, d: Demand, saturated_translation: bool) -> None:
        """Freeze only the axis that saturated the translation, for the next step's PIDs."""
        if saturated_translation:
            # The axis whose demand, as a share of its own full authority, is the larger (both
            # when equal, or when each alone exceeds its authority). A small correction on the
            # other axis keeps integrating.
            rx = abs(d.fx_n) / self._mixer.fx_max_n
            ry = abs(d.fy_n) / self._mixer.fy_max_n
            self._sat_sign_x = _sign(d.fx_n) if (rx >= ry or rx >= 1.0) else 0.0
            self._sat_sign_y = _sign(d.fy_n) if (ry >= rx or ry >= 1.0) else 0.0
        else:
            self._sat_sign_x = self._sat_sign_y = 0.0

    def _advance_time(self, t_s: float) -> float:
        """The interval to integrate over at sample time `t_s` (0 for any gap; see the module)."""
        last = self._last_t_s
        if self._gap:
            # After imu_lost / reset_time_base: start afresh from this sample.
            self._gap = False
            self._last_t_s = t_s
            self._attitude.reset()
            self._lag.reset()
            self._window.reset()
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
        if dt > self._params.safety.max_step_dt_s:
            self._attitude.reset()  # re-seed from this sample rather than integrate the gap
            return 0.0
        return dt

    def _neutral_step(
        self, ms: ModeState, roll: float, pitch: float, q_rate: float, r_rate: float, dt: float
    ) -> ControllerStep:
        # A non-finite estimate is reported as 0 (the status must stay publishable).
        roll, pitch, q_rate, r_rate = (x if math.isfinite(x) else 0.0
                                       for x in (roll, pitch, q_rate, r_rate))
        self._last_mz_cmd_n_m = 0.0
        self._delivered, self._feedback = (0.0, 0.0, 0.0), (0.0, 0.0)
        return ControllerStep(
            arming=ms.arming,
            param_preset=self._preset,
            flight_mode=ms.flight_mode,
            throttle_norm=NEUTRAL_THROTTLE,
            window_phase=WindowPhase.IDLE,
            time_in_window_s=0.0,
            window_count=self._window.window_count,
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
            stop=self._last_stop,
            internal_faults=self._internal_faults,
            roll_rad=roll,
            dt_s=dt,
        )
