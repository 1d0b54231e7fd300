"""The controller core: attitude -> mode machine -> interaction window -> flight law -> mixer.

`HybridController.step` is called once per IMU sample with the sample's own time stamp, and may be
called again at once with the same time stamp when a pilot command event arrives (dt = 0 then:
nothing is integrated, the new command takes effect). Pure: no zenoh, rerun, clock or environment.

What the sticks mean in each flight mode is the flight law's (services/controller/laws/); the
window (event detection, scheduler, per-phase policy) is `InteractionWindow`; the mode machine
(arming, failsafes) is `ModeMachine`. DISARMED and FAILSAFE hold every motor neutral. Heave
drives the vertical thrusters in every flight mode and phase (the same here for every law).

IMU loss (the service's API): while no valid IMU sample arrives the service's watchdog calls
`imu_lost` on its own clock estimate instead of `step`; the mode machine goes FAILSAFE
(IMU_LOST), the motors are neutral and a status is still produced. Recovery follows the
pilot-loss rule (an IMU sample again, then a fresh pilot command with the sticks centred resumes
the previous flight mode; `failsafe_disarm_s` in FAILSAFE disarms). `reset_time_base` tells the
controller that the next sample's stamp is on a new clock (a driver restart).

Gaps are never integrated. The first step after `imu_lost`, after `reset_time_base`, or after an
undeclared gap longer than `safety.max_step_dt_s` uses dt = 0: the PIDs integrate nothing, and
the attitude filter re-seeds from the sample's own attitude (or accelerometer tilt) instead of
propagating a stale gyro over the gap. Resetting rather than clamping dt because nothing measured
spans the gap: any dt > 0 would integrate a rate that was never observed. After `imu_lost` and
`reset_time_base` the laws' state (integrators, stabiliser, windows, motor-lag model) restarts
too: the motors were neutral (or the vehicle restarted), so the old state describes nothing.

Which law flies which mode is `services/controller/law_table.py`; what a step returns is
`ControllerStep` (`services/controller/step.py`).
"""

from __future__ import annotations

from schemas.common import Mode, WindowPhase
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.attitude import AttitudeEstimator
from services.controller.interaction import IDLE_STATE, InteractionWindow
from services.controller.law_table import LAW_SECTIONS, build_law
from services.controller.laws import Demand, FlightLaw, LawContext
from services.controller.mixer import Mixer
from services.controller.modes import DEFAULT_FLIGHT_MODE, ModeMachine, ModeState
from services.controller.params import SECTIONS, ControllerParams
from services.controller.stabiliser import YawLagModel
from services.controller.step import NEUTRAL_THROTTLE, STATUS_FIELDS, ControllerStep, Throttle6

__all__ = [  # the step's types and the law table live beside this module; found here too
    "LAW_SECTIONS", "NEUTRAL_THROTTLE", "STATUS_FIELDS", "ControllerStep", "HybridController",
    "Throttle6", "build_law",
]


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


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
        self._laws: dict[Mode, FlightLaw] = {}
        self._window = InteractionWindow(params.window, params.events)
        self._configure(params, set(SECTIONS))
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

    def law(self, mode: Mode) -> FlightLaw:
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
        """Run-time update, effective at the next step, with the reset rules of params.py."""
        old = self._params
        changed = {s for s in SECTIONS if getattr(old, s) != getattr(params, s)}
        self._params = params
        self._configure(params, changed)

    def _configure(self, p: ControllerParams, changed: set[str]) -> None:
        m = self._modes
        m.pilot_timeout_s = p.safety.pilot_timeout_s
        m.failsafe_disarm_s = p.safety.failsafe_disarm_s
        m.neutral_tolerance_norm = p.safety.neutral_tolerance_norm
        self._attitude.fused_time_constant_s = p.attitude.fused_time_constant_s
        self._attitude.accel_time_constant_s = p.attitude.tilt_time_constant_s
        self._lag.tau_s = p.stabiliser.motor_lag_anticipation_s
        for mode, sections in LAW_SECTIONS.items():
            if mode not in self._laws or changed.intersection(sections):
                self._laws[mode] = build_law(mode, p, self._mixer, self._vehicle)
        if changed & {"window", "events"}:
            self._window.configure(p.window, p.events)
        self._heave_gain = p.vertical.heave_gain
        self._descent_comp_n = p.vertical.descent_compensation_n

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
        p_rate, q_rate, r_rate = imu.gyro_rad_s
        ms = self._modes.update(t_s, pilot, pilot_age_s)
        if ms.changed:
            self._reset_laws()
        if not ms.armed or pilot is None:
            self._last_mz_cmd_n_m = 0.0
            return self._neutral_step(ms, roll, pitch, q_rate, r_rate, dt)

        sticks = (pilot.surge_norm, pilot.sway_norm, pilot.heave_norm, pilot.yaw_norm)
        law = self._laws[ms.mode]
        window = IDLE_STATE
        if law.windowed:
            self._window.set_law_policy(law.release_tail_s, law.tail_fade_s, law.protect_window)
            window = self._window.update(t_s, sticks, forced=ms.changed)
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
        d = law.demand(ctx)
        mix = self._mixer.mix(d.fx_n, d.fy_n, d.fz_n, d.mz_n_m)
        self._anti_windup(d, mix.saturated_translation)
        self._last_mz_cmd_n_m = mix.mz_n_m
        # What the mixer delivered of the stabiliser's torque (the rest of mz is the stick's).
        stab = d.stabiliser_torque_n_m + (mix.mz_n_m - d.mz_n_m) if d.stabiliser_torque_n_m else 0.0
        ref = window.reference if law.windowed else sticks
        return ControllerStep(
            armed=True,
            throttle_norm=mix.throttle_norm,
            mode=ms.mode,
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

    def _reset_laws(self) -> None:
        for law in self._laws.values():
            law.reset()
        self._window.reset()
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
        if dt > self._params.safety.max_step_dt_s:
            self._attitude.reset()  # re-seed from this sample rather than integrate the gap
            return 0.0
        return dt

    def _neutral_step(
        self, ms: ModeState, roll: float, pitch: float, q_rate: float, r_rate: float, dt: float
    ) -> ControllerStep:
        return ControllerStep(
            armed=False,
            throttle_norm=NEUTRAL_THROTTLE,
            mode=ms.mode,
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
            roll_rad=roll,
            dt_s=dt,
        )
