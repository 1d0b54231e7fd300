"""Run-time tunable parameters of the controller, one frozen section per concern (SI units).

Pure: no zenoh, rerun, wall clock or environment. Names are dotted, `section.field`
(`window.balancing_s`); the service's parameter queryable lists `param_values(params)` for a get
and calls `apply_param_update(params, values)` for a set, so a refused set leaves the running
parameters untouched and says why in one line. `values` may be dotted (`{"window.balancing_s":
0.12}`), nested (`{"window": {"balancing_s": 0.12}}`, what `blimp param set window.balancing_s=
0.12` sends) or one of the flat names of the first release (`LEGACY_NAMES`, kept until every
caller has moved).

What each parameter declares, beside its bounds and meaning (`meta`, in the JSON Schema too, read
back as `PARAM_INFO`): its unit and whether it may change while the vehicle is armed. The
`safety` section may not: a set that would change one of its values while armed is refused
("safety.pilot_timeout_s cannot change while armed: disarm first"); the caller says whether the
vehicle is armed. Every caller of a set (`blimp param set`, the MAVLink bridge's PARAM_SET, a
config file) goes through `apply_param_update`, so the window rule (`WINDOW_RULE`) and the lock
are the same for all of them. The `safety` timeouts must also keep their order with the other
services' (`services.common.timeouts`); the caller that knows those (the controller service, the
CLI at start) checks `controller_timeouts(params, imu_timeout_s)`.

Reset rules when a set takes effect (`HybridController.set_params`, at the next step):
- window, events: the running window is abandoned and event detection starts from the current
  sticks (the next event opens a window with the new timing); the window count is kept.
- balancing, stabiliser, assist_rate, continuous, turn: every law built from a changed section is
  rebuilt: its integrators, bang-bang state and rate reference start from zero.
- attitude: the filter continues from its estimate with the new time constants.
- vertical: stateless; takes effect at once.
- safety: set only while disarmed (locked while armed, see above); takes effect at once.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from services.common.timeouts import DOCUMENTED, Timeouts
from services.controller.param_meta import ParamInfo, declarations, meta

_WINDOW_SUM_TOLERANCE_S = 1e-9


class _Section(BaseModel):
    # Strict: a string is never coerced to a number or a boolean ("1.0", "on" are refused).
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, strict=True)


class WindowParams(_Section):
    """The preemptive interaction window and its per-phase policy (paper: 200 = 100 + 100 ms)."""

    window_s: float = Field(
        0.2,
        gt=0.0,
        le=2.0,
        description="T_w: interaction window, s; the human perception-reaction time (paper: 0.2).",
        json_schema_extra=meta("s"),
    )
    balancing_s: float = Field(
        0.1, ge=0.0, le=2.0, description="T_b: balancing phase at the start of each window, s.",
        json_schema_extra=meta("s"),
    )
    stabilising_s: float = Field(
        0.1,
        ge=0.0,
        le=2.0,
        description="T_s: stabilising phase after the balancing phase, s. balancing_s + "
        "stabilising_s = window_s, always: a set that names only some of the three has the "
        "sum completed by the one it does not name (WINDOW_RULE).",
        json_schema_extra=meta("s"),
    )
    hand_back: Literal["repeat", "literal"] = Field(
        "literal",
        description="When control is handed back: 'repeat' runs windows back to back while any "
        "stick is held (the human has the vehicle alone only with the sticks centred); "
        "'literal' (the paper's words) runs one window per command event, then the sticks alone "
        "until the next event, even while a stick is held (the default: ASSIST is the paper; "
        "'repeat' is the preset held-repeat).",
        json_schema_extra=meta(""),
    )
    protected_s: float = Field(
        0.1,
        ge=0.0,
        le=2.0,
        description="An event in the first protected_s of a window does not restart it: inside "
        "the balancing phase that phase executes the new command (the laws read the sticks at "
        "every step, so nothing of it waits); after it, the next window opens when the "
        "protection ends. 0: the paper's literal preemption; 0.1 (default): no balancing "
        "phase is cut short. ASSIST_TURN protects its whole window (turn.protect_window).",
        json_schema_extra=meta("s"),
    )
    pid_in_stabilising_phase: bool = Field(
        False,
        description="Keep the pitch PID running through the stabilising phase (it damps the "
        "swing further: the presets held-repeat and pid-through); false (the default) runs it in "
        "the balancing phase only, as the paper states.",
        json_schema_extra=meta(""),
    )
    stabiliser_release_before_end_s: float = Field(
        0.0,
        ge=0.0,
        le=0.5,
        description="Stop the bang-bang this long before the stabilising phase ends, s, so the "
        "torque still lagging in the motors (tau_m ~ 0.05 s) is delivered inside the phase; "
        "0 (the paper) pushes to the end of the phase. At most stabilising_s.",
        json_schema_extra=meta("s"),
    )

    @model_validator(mode="after")
    def _phases_fill_the_window(self) -> WindowParams:
        total = self.balancing_s + self.stabilising_s
        if not math.isclose(total, self.window_s, rel_tol=0.0, abs_tol=_WINDOW_SUM_TOLERANCE_S):
            raise ValueError(
                f"balancing_s + stabilising_s ({total:g}) must equal window_s ({self.window_s:g})"
            )
        if self.stabiliser_release_before_end_s > self.stabilising_s + _WINDOW_SUM_TOLERANCE_S:
            raise ValueError(
                f"stabiliser_release_before_end_s ({self.stabiliser_release_before_end_s:g}) "
                f"must not exceed stabilising_s ({self.stabilising_s:g})"
            )
        return self


class EventParams(_Section):
    """What a new command is, for a hand on an analog stick (docs/controller.md, "Events")."""

    threshold_norm: float = Field(
        0.08,
        gt=0.0,
        le=1.0,
        description="A stick axis at rest moving more than this from where it rested is a new "
        "command (onset); a moving stick coming back more than this from the furthest point "
        "of its movement is one too (reversal). Normalised stick units; 0.08 is four times the "
        "0.02 RMS of physiological tremor (the paper's step-wise reading used 0.05).",
        json_schema_extra=meta("stick"),
    )
    tremor_filter_s: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Time constant of the low-pass through which a moving stick's extreme and "
        "reversals are judged, s; removes ~75 % of 8-12 Hz tremor, passes 150-300 ms hand "
        "moves (0: raw sticks).",
        json_schema_extra=meta("s"),
    )
    settle_s: float = Field(
        0.15,
        gt=0.0,
        le=2.0,
        description="A movement ends when the stick has not moved further for this long, s; "
        "then the stick rests where it settled.",
        json_schema_extra=meta("s"),
    )
    drift_time_constant_s: float = Field(
        1.0,
        gt=0.0,
        le=60.0,
        description="A resting stick's reference follows its filtered position with this time "
        "constant, s, so slow drift of the thumb is not mistaken for a command.",
        json_schema_extra=meta("s"),
    )
    debounce_s: float = Field(
        0.05,
        ge=0.0,
        le=0.2,
        description="Minimum time between two stick events, s; a change inside it fires when "
        "it ends if it still stands. Button and mode events are never debounced.",
        json_schema_extra=meta("s"),
    )


class BalancingParams(_Section):
    """The balancing controller of the windowed laws: pitch (and roll) PID around the command."""

    kp_n_per_rad: float = Field(
        0.6, ge=0.0, le=10.0, description="Kp: horizontal force per rad of pitch error, N/rad.",
        json_schema_extra=meta("N/rad"),
    )
    ki_n_per_rad_s: float = Field(
        0.3,
        ge=0.0,
        le=10.0,
        description="Ki: force per rad*s of integrated pitch error, N/(rad s).",
        json_schema_extra=meta("N/(rad s)"),
    )
    kd_n_s_per_rad: float = Field(
        0.45,
        ge=0.0,
        le=10.0,
        description="Kd: force per rad/s of pitch rate (gyro), N s/rad. At the 0.26 m thruster "
        "lever this is the term that damps the swing.",
        json_schema_extra=meta("N s/rad"),
    )
    integrator_limit_n: float = Field(
        0.02, ge=0.0, le=1.0, description="Clamp on the integral term's force, N (anti-windup).",
        json_schema_extra=meta("N"),
    )
    output_limit_n: float = Field(
        0.06, gt=0.0, le=1.0, description="Clamp on the PID's correction around the command, N.",
        json_schema_extra=meta("N"),
    )
    planar_authority_fraction: float = Field(
        0.85,
        gt=0.0,
        le=1.0,
        description="Full surge/sway stick commands this fraction of the full planar force; "
        "the rest is headroom for the PID and yaw authority for the stabiliser. MANUAL: 1.",
        json_schema_extra=meta("fraction"),
    )
    theta0_per_surge_rad: float = Field(
        0.157,
        ge=0.0,
        le=0.6,
        description="Balancing target theta0 per unit surge stick, rad: the GT-MAB's balance "
        "pitch for the full-stick force, sin(theta0) = F r2 / (m g r1), F = 0.85 * 0.084 N.",
        json_schema_extra=meta("rad/stick"),
    )


class StabiliserParams(_Section):
    """The stabilising controller: bang-bang on omega_z (or on its error to a rate request)."""

    deadband_rad_s: float = Field(
        0.01, ge=0.0, le=0.5, description="|omega_z| (anticipated) below which it stops, rad/s.",
        json_schema_extra=meta("rad/s"),
    )
    hysteresis_rad_s: float = Field(
        0.01,
        ge=0.0,
        le=0.5,
        description="Extra |omega_z| above the deadband needed to start pushing, rad/s; keeps "
        "gyro noise from chattering the bang-bang.",
        json_schema_extra=meta("rad/s"),
    )
    u_fraction: float = Field(
        1.0,
        gt=0.0,
        le=1.0,
        description="Bang-bang amplitude u as a fraction of the yaw torque the mixer has left "
        "after the translational command.",
        json_schema_extra=meta("fraction"),
    )
    motor_lag_anticipation_s: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Motor lag tau_m assumed to predict the yaw rate the thrust still in the "
        "motors will add, s (0 switches anticipation off).",
        json_schema_extra=meta("s"),
    )


class AssistRateParams(_Section):
    """ASSIST_RATE: the paper's window with the yaw stick as a turn-rate request inside it."""

    max_yaw_rate_rad_s: float = Field(
        0.15,
        gt=0.0,
        le=1.0,
        description="Turn rate r_cmd at full yaw stick, rad/s: what one 100 ms stabilising "
        "phase can take back below 0.05 rad/s when the stick is released.",
        json_schema_extra=meta("rad/s"),
    )
    yaw_kp_n_m_s_per_rad: float = Field(
        0.06,
        ge=0.0,
        le=1.0,
        description="Balancing-phase yaw torque per rad/s of (r_cmd - omega_z), N m s/rad, "
        "clamped to the stick's torque; default Iz / 0.1 s.",
        json_schema_extra=meta("N m s/rad"),
    )


class ContinuousParams(_Section):
    """CONTINUOUS: the conventional always-on stabiliser, with its own gains and limits."""

    kp_n_per_rad: float = Field(
        0.6, ge=0.0, le=10.0, description="Pitch Kp, N/rad.",
        json_schema_extra=meta("N/rad"),
    )
    ki_n_per_rad_s: float = Field(
        0.3, ge=0.0, le=10.0, description="Pitch Ki, N/(rad s).",
        json_schema_extra=meta("N/(rad s)"),
    )
    kd_n_s_per_rad: float = Field(
        0.45, ge=0.0, le=10.0, description="Pitch Kd, N s/rad.",
        json_schema_extra=meta("N s/rad"),
    )
    integrator_limit_n: float = Field(
        0.02, ge=0.0, le=1.0, description="Integral clamp, N.",
        json_schema_extra=meta("N"),
    )
    output_limit_n: float = Field(
        0.06, gt=0.0, le=1.0, description="PID correction clamp, N.",
        json_schema_extra=meta("N"),
    )
    planar_authority_fraction: float = Field(
        0.85, gt=0.0, le=1.0, description="Full surge/sway stick -> this fraction of full force.",
        json_schema_extra=meta("fraction"),
    )
    theta0_per_surge_rad: float = Field(
        0.157, ge=0.0, le=0.6, description="Pitch target per unit surge stick, rad.",
        json_schema_extra=meta("rad/stick"),
    )
    yaw_rate_kp_n_m_s_per_rad: float = Field(
        0.02, ge=0.0, le=1.0, description="Yaw-rate Kp, N m s/rad.",
        json_schema_extra=meta("N m s/rad"),
    )
    yaw_rate_ki_n_m_per_rad: float = Field(
        0.01, ge=0.0, le=1.0, description="Yaw-rate Ki, N m/rad.",
        json_schema_extra=meta("N m/rad"),
    )
    max_yaw_rate_rad_s: float = Field(
        0.5,
        gt=0.0,
        le=3.0,
        description="Yaw-rate setpoint at full yaw stick, rad/s (ArduPilot Blimp MAX_VEL_YAW).",
        json_schema_extra=meta("rad/s"),
    )


class TurnParams(_Section):
    """ASSIST_TURN (the default): a turn-rate stick map the pilot owns, feedback in the window."""

    max_yaw_rate_rad_s: float = Field(
        0.4,
        gt=0.0,
        le=2.0,
        description="Turn rate requested at full yaw stick, rad/s (ArduPilot Blimp: 0.5; 0.4 "
        "keeps the stop after a release within ~0.6 s at the 0.71 rad/s^2 of surge 0.4).",
        json_schema_extra=meta("rad/s"),
    )
    yaw_accel_rad_s2: float = Field(
        0.5,
        gt=0.0,
        le=2.0,
        description="The stick map's rate reference changes at most this fast, rad/s^2: below "
        "the 0.71 rad/s^2 yaw authority at surge 0.4, so feedback keeps headroom.",
        json_schema_extra=meta("rad/s^2"),
    )
    rate_time_constant_s: float = Field(
        0.25,
        gt=0.0,
        le=2.0,
        description="The rate reference approaches the requested rate with this time constant "
        "once within the acceleration limit, s.",
        json_schema_extra=meta("s"),
    )
    yaw_drag_fraction: float = Field(
        1.0,
        ge=0.0,
        le=2.0,
        description="Hold torque of the stick map as a fraction of the vehicle's modelled yaw "
        "drag times the reference rate (1: the model's; feedback in the window trims the rest).",
        json_schema_extra=meta("fraction"),
    )
    yaw_kp_n_m_s_per_rad: float = Field(
        0.06,
        ge=0.0,
        le=1.0,
        description="Balancing-phase yaw torque per rad/s of (reference - omega_z), N m s/rad.",
        json_schema_extra=meta("N m s/rad"),
    )
    expo: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="Stick-to-rate curve: r = max_yaw_rate ((1 - expo) y + expo y^3); 0 is "
        "linear, larger keeps small sticks fine while full stick reaches max_yaw_rate.",
        json_schema_extra=meta("fraction"),
    )
    shaping: Literal["none", "zv"] = Field(
        "none",
        description="'zv' shapes the pilot's surge, sway and turn-rate commands with a "
        "zero-vibration shaper on the vehicle's swing (two steps half a period apart), so the "
        "pilot's own commands do not ring the pendulum; 'none' passes them straight.",
        json_schema_extra=meta(""),
    )
    planar_authority_fraction: float = Field(
        0.85,
        gt=0.0,
        le=1.0,
        description="Full surge/sway stick commands this fraction of the full planar force in "
        "ASSIST_TURN (MANUAL: 1; the rest is yaw and PID headroom).",
        json_schema_extra=meta("fraction"),
    )
    hand_back: Literal["repeat", "literal"] = Field(
        "repeat",
        description="ASSIST_TURN's own window policy: 'repeat' runs windows back to back while a "
        "stick is held; 'literal' one window per command event (then the stick map alone), "
        "plus the release tail.",
        json_schema_extra=meta(""),
    )
    protect_window: bool = Field(
        True,
        description="No event cuts an ASSIST_TURN window short: a new command takes effect at "
        "once through the stick map (every phase), and its window opens when the running one "
        "ends, so every window keeps its stabilising phase. False: window.protected_s.",
        json_schema_extra=meta(""),
    )
    release_tail_s: float = Field(
        2.0,
        ge=0.0,
        le=5.0,
        description="After the sticks centre, windows continue this long, s: stopping 0.4 "
        "rad/s takes >= 0.56 s at surge 0.4 and the 1.43 s swing needs action over more than "
        "a period, and every second of tail is a second not handed back (hard rings, analog "
        "pilot, 50 flights each: median swing 3 s after release 0.027 deg at 1.5 s, 0.018 at "
        "2.0 and 2.5 s, 0.016 at 3.5 s; steady time handed back 77, 69, 61, 44 %).",
        json_schema_extra=meta("s"),
    )
    tail_fade_s: float = Field(
        1.25,
        ge=0.0,
        le=5.0,
        description="The last part of the tail over which the automatic action fades to zero, "
        "s (cutting it at once brings the swing back). At most release_tail_s.",
        json_schema_extra=meta("s"),
    )

    pitch_kd_n_s_per_rad: float = Field(
        0.6,
        ge=0.0,
        le=10.0,
        description="ASSIST_TURN's balancing Kd in its windows, force per rad/s of pitch rate "
        "(balancing.kd_n_s_per_rad stays ASSIST's): 0.6 brought RMS omega_y from 1.05x "
        "CONTINUOUS's to 0.79-0.89x on the hard rings at no cost in rings or time; 0.8 lowers "
        "it further but passes fewer rings.",
        json_schema_extra=meta("N s/rad"),
    )
    tail_kd_n_s_per_rad: float = Field(
        0.45,
        ge=0.0,
        le=10.0,
        description="Kd of the release tail's damper (tail_balance = damp), N s/rad: a larger "
        "gain than the windows' overshoots the coasting swing through the motors' lag (0.6 "
        "left 1.8x the swing 3 s after a release from surge 0.6 and yaw 0.5).",
        json_schema_extra=meta("N s/rad"),
    )
    tail_balance: Literal["hold", "damp"] = Field(
        "damp",
        description="The pitch and roll loops in the release tail. 'damp': only damping, Kd "
        "times the gyro rate less its slow mean (the gyro's bias, a mean over two swing "
        "periods), so the force the tail fades out is the swing's damping alone and its end "
        "leaves no step of the balance to swing on; 'hold': the balancing PID keeps holding "
        "the pitch target until the tail has faded (its held force is released at the end).",
        json_schema_extra=meta(""),
    )
    deflected_yaw_norm: float = Field(
        0.15,
        ge=0.0,
        le=1.0,
        description="A yaw stick beyond this is a clear turn request the law never fights "
        "(turn.opposing_torque_fraction); twice the hand's tremor and drift.",
        json_schema_extra=meta("stick"),
    )
    opposing_torque_fraction: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="While |yaw stick| > deflected_yaw_norm, the yaw torque may point against "
        "the stick by at most this fraction of the full yaw couple (0: never; an overshoot is "
        "then braked by cutting the torque and the yaw drag, or by the pilot's own stick; 1: no "
        "limit, the rate feedback brakes it).",
        json_schema_extra=meta("fraction"),
    )

    @model_validator(mode="after")
    def _fade_within_tail(self) -> TurnParams:
        if self.tail_fade_s > self.release_tail_s + _WINDOW_SUM_TOLERANCE_S:
            raise ValueError(
                f"tail_fade_s ({self.tail_fade_s:g}) must not exceed release_tail_s "
                f"({self.release_tail_s:g})"
            )
        return self


class TransferParams(_Section):
    """Mode switches: how a mode entered mid-flight joins what the sticks ask of it."""

    yaw_accel_rad_s2: float = Field(
        0.1, gt=0.0, le=2.0,
        description="A rate mode entered mid-turn (ASSIST_RATE, ASSIST_TURN, CONTINUOUS) starts "
        "its rate reference at the measured yaw rate and joins the stick's rate at most this "
        "fast, rad/s^2; 0.1 asks Iz a = 0.0006 N m, a tenth of the yaw authority.",
        json_schema_extra=meta("rad/s^2"),
    )
    feedback_blend_s: float = Field(
        0.8, ge=0.0, le=2.0,
        description="After a mode is entered its planar feedback (the balancing PID's force) "
        "is blended in from what the previous mode's was over this time, s: the new PID acts "
        "on a swing the old mode left without a step in force (0: at once). 0.8: entering "
        "ASSIST_TURN (Kd 0.6) from a steady MANUAL surge went 0.0059 N past both modes' "
        "steady force over 0.5 s, 0.0031 N over 0.8 s (python -m tests.controller.bumps).",
        json_schema_extra=meta("s"),
    )


class VerticalParams(_Section):
    heave_gain: float = Field(
        1.0, ge=0.0, le=1.0, description="Heave stick to vertical force, fraction of authority.",
        json_schema_extra=meta("fraction"),
    )
    descent_compensation_n: float = Field(
        0.0,
        ge=0.0,
        le=0.1,
        description="Extra upward force at full surge (scaled by |surge|) to offset the descent "
        "in forward flight, N; 0 leaves altitude to the pilot.",
        json_schema_extra=meta("N"),
    )


class AttitudeParams(_Section):
    fused_time_constant_s: float = Field(
        0.2,
        ge=0.0,
        le=30.0,
        description="With a fused attitude: complementary filter time constant, s (0 = raw).",
        json_schema_extra=meta("s"),
    )
    tilt_time_constant_s: float = Field(
        0.5,
        ge=0.0,
        le=30.0,
        description="Without a fused attitude: complementary filter time constant on the "
        "accelerometer tilt, s (0 = raw tilt). A gyro bias b offsets the estimate by ~b tau.",
        json_schema_extra=meta("s"),
    )


class SafetyParams(_Section):
    """Failsafe timing and arming thresholds: locked while armed (`changeable_while_armed`), and
    the timeouts ordered with the other services' (`services.common.timeouts`)."""

    pilot_timeout_s: float = Field(
        DOCUMENTED.pilot_timeout_s,
        gt=0.0,
        le=5.0,
        description="A pilot command older than this (or none) puts an armed vehicle in "
        "FAILSAFE, motors neutral, s (PX4: 0.5, ArduPilot: 1.0).",
        json_schema_extra=meta("s", changeable_while_armed=False),
    )
    failsafe_disarm_s: float = Field(
        DOCUMENTED.failsafe_disarm_s,
        gt=0.0,
        le=600.0,
        description="After this long in FAILSAFE the vehicle disarms, s.",
        json_schema_extra=meta("s", changeable_while_armed=False),
    )
    neutral_tolerance_norm: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Sticks within this of centre count as neutral for arming and resuming.",
        json_schema_extra=meta("stick", changeable_while_armed=False),
    )
    max_step_dt_s: float = Field(
        DOCUMENTED.max_step_dt_s,
        gt=0.0,
        le=1.0,
        description="A step more than this after the previous IMU sample is a gap: it integrates "
        "nothing and the attitude filter re-seeds from the sample, s (at most the driver's "
        "motor timeout and the controller's IMU timeout: services.common.timeouts).",
        json_schema_extra=meta("s", changeable_while_armed=False),
    )


class ControllerParams(_Section):
    """Every gain, time and threshold of the controller, by section."""

    window: WindowParams = WindowParams()
    events: EventParams = EventParams()
    balancing: BalancingParams = BalancingParams()
    stabiliser: StabiliserParams = StabiliserParams()
    assist_rate: AssistRateParams = AssistRateParams()
    continuous: ContinuousParams = ContinuousParams()
    turn: TurnParams = TurnParams()
    transfer: TransferParams = TransferParams()
    vertical: VerticalParams = VerticalParams()
    attitude: AttitudeParams = AttitudeParams()
    safety: SafetyParams = SafetyParams()

    def get(self, dotted: str) -> Any:
        """The value of `section.field`."""
        section, _, name = dotted.partition(".")
        return getattr(getattr(self, section), name)


SECTIONS: tuple[str, ...] = tuple(ControllerParams.model_fields)

LEGACY_NAMES: dict[str, str] = {
    "window_s": "window.window_s",
    "balancing_s": "window.balancing_s",
    "stabilising_s": "window.stabilising_s",
    "pid_in_stabilising_phase": "window.pid_in_stabilising_phase",
    "stabiliser_release_before_end_s": "window.stabiliser_release_before_end_s",
    "event_threshold_norm": "events.threshold_norm",
    "event_debounce_s": "events.debounce_s",
    "pitch_kp_n_per_rad": "balancing.kp_n_per_rad",
    "pitch_ki_n_per_rad_s": "balancing.ki_n_per_rad_s",
    "pitch_kd_n_s_per_rad": "balancing.kd_n_s_per_rad",
    "pitch_integrator_limit_n": "balancing.integrator_limit_n",
    "pitch_output_limit_n": "balancing.output_limit_n",
    "planar_authority_fraction": "balancing.planar_authority_fraction",
    "theta0_per_surge_rad": "balancing.theta0_per_surge_rad",
    "stabiliser_deadband_rad_s": "stabiliser.deadband_rad_s",
    "stabiliser_hysteresis_rad_s": "stabiliser.hysteresis_rad_s",
    "stabiliser_u_fraction": "stabiliser.u_fraction",
    "motor_lag_anticipation_s": "stabiliser.motor_lag_anticipation_s",
    "heave_gain": "vertical.heave_gain",
    "descent_compensation_n": "vertical.descent_compensation_n",
    "attitude_filter_time_constant_s": "attitude.fused_time_constant_s",
    "tilt_filter_time_constant_s": "attitude.tilt_time_constant_s",
    "pilot_timeout_s": "safety.pilot_timeout_s",
    "failsafe_disarm_s": "safety.failsafe_disarm_s",
    "neutral_tolerance_norm": "safety.neutral_tolerance_norm",
    "max_step_dt_s": "safety.max_step_dt_s",
    "continuous_pitch_kp_n_per_rad": "continuous.kp_n_per_rad",
    "continuous_pitch_ki_n_per_rad_s": "continuous.ki_n_per_rad_s",
    "continuous_pitch_kd_n_s_per_rad": "continuous.kd_n_s_per_rad",
    "continuous_yaw_rate_kp_n_m_s_per_rad": "continuous.yaw_rate_kp_n_m_s_per_rad",
    "continuous_yaw_rate_ki_n_m_per_rad": "continuous.yaw_rate_ki_n_m_per_rad",
    "continuous_max_yaw_rate_rad_s": "continuous.max_yaw_rate_rad_s",
    "assist_rate_max_yaw_rate_rad_s": "assist_rate.max_yaw_rate_rad_s",
    "assist_rate_yaw_kp_n_m_s_per_rad": "assist_rate.yaw_kp_n_m_s_per_rad",
}
"""The flat names of the first release -> their dotted names. Readable as attributes of
ControllerParams too (`params.window_s`), until the experiment package has moved."""


def _legacy_property(dotted: str) -> property:
    return property(lambda self: self.get(dotted), doc=f"Legacy alias of `{dotted}`.")


for _flat, _dotted in LEGACY_NAMES.items():
    setattr(ControllerParams, _flat, _legacy_property(_dotted))


def dotted_names() -> tuple[str, ...]:
    """Every parameter's dotted name, in declaration order."""
    return tuple(
        f"{section}.{name}"
        for section, info in ControllerParams.model_fields.items()
        for name in info.annotation.model_fields  # type: ignore[union-attr]
    )


def param_values(params: ControllerParams) -> dict[str, Any]:
    """Every parameter by dotted name, JSON-ready: what the param queryable lists."""
    dumped = params.model_dump(mode="json")
    return {f"{s}.{n}": v for s, fields in dumped.items() for n, v in fields.items()}


def _flatten(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and name in SECTIONS:
            out.update(_flatten(value, name + "."))
        else:
            out[LEGACY_NAMES.get(name, name)] = value
    return out


def apply_param_update(params: ControllerParams, values: dict[str, Any], *,
                       armed: bool = False) -> ControllerParams:
    """`params` with `values` applied and re-validated; ValueError with a one-line reason if not.

    `armed`: the vehicle is armed now, so a change of a parameter that is not
    `changeable_while_armed` is refused (setting it to the value it has is not a change)."""
    flat = _flatten(values)
    known = set(dotted_names())
    unknown = sorted(set(flat) - known)
    if unknown:
        raise ValueError(f"unknown parameter(s): {', '.join(unknown)}")
    flat = complete_window(params.window, flat)
    if armed:
        locked = sorted(n for n, v in flat.items()
                        if not PARAM_INFO[n].changeable_while_armed and v != params.get(n))
        if locked:
            raise ValueError(f"{', '.join(locked)} cannot change while armed: disarm first")
    merged = params.model_dump()
    for dotted, value in flat.items():
        section, _, name = dotted.partition(".")
        merged[section][name] = value
    try:
        return ControllerParams.model_validate(merged)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "(params)"
        msg = str(first["msg"]).removeprefix("Value error, ")
        reason = f"{loc}: {msg}" if first["loc"] else msg
        raise ValueError(reason) from exc


def controller_timeouts(params: ControllerParams, imu_timeout_s: float,
                        others: Timeouts = DOCUMENTED) -> Timeouts:
    """The timeouts a controller with `params` and `imu_timeout_s` runs with, the driver's taken
    from `others` (its documented values unless the caller configured both): what
    `services.common.timeouts.check_order` judges at start and at each set."""
    s = params.safety
    return replace(others, max_step_dt_s=s.max_step_dt_s, imu_timeout_s=imu_timeout_s,
                   pilot_timeout_s=s.pilot_timeout_s, failsafe_disarm_s=s.failsafe_disarm_s)


WINDOW_S, BALANCING_S, STABILISING_S = "window.window_s", "window.balancing_s", \
    "window.stabilising_s"
WINDOW_RULE = (
    "balancing_s + stabilising_s = window_s, always. The durations a set names are kept as "
    "given; one it does not name makes up the sum: one phase named alone keeps window_s (the other "
    "phase takes the rest), window_s named alone keeps balancing_s (stabilising_s takes the rest), "
    "two named give the third; all three named must add up."
)
"""The one window rule, for every caller (CLI, the controller's queryable, MAVLink PARAM_SET):
MAVLink sets one parameter at a time, so a rule that refused a phase set alone would leave the
phases unchangeable there."""


def complete_window(current: WindowParams, flat: dict[str, Any]) -> dict[str, Any]:
    """`flat` (dotted names) with the window duration `WINDOW_RULE` implies added.

    A value that is not a number is left for validation to refuse; a completion that leaves a
    duration negative is refused here, saying what to set instead."""
    named = {n: flat[n] for n in (WINDOW_S, BALANCING_S, STABILISING_S) if n in flat}
    if len(named) in (0, 3) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in named.values()):
        return flat
    window = named.get(WINDOW_S, current.window_s)
    if STABILISING_S not in named:
        balancing = named.get(BALANCING_S, current.balancing_s)
        missing, value = STABILISING_S, window - balancing
    elif BALANCING_S not in named:
        missing, value = BALANCING_S, window - named[STABILISING_S]
    else:
        missing, value = WINDOW_S, named[BALANCING_S] + named[STABILISING_S]
    value = round(value, 9)  # 0.2 - 0.12 is 0.08000000000000002: keep the decimal meant
    if value < 0.0:
        given = ", ".join(f"{n}={v:g}" for n, v in named.items())
        raise ValueError(
            f"{given} leaves {missing} {value:g} (window_s {current.window_s:g}, balancing_s "
            f"{current.balancing_s:g}): set window_s and both phases together")
    return {**flat, missing: value}


PARAM_INFO: dict[str, ParamInfo] = declarations(ControllerParams)
"""Every parameter's declaration, by dotted name, in declaration order."""
