"""Run-time tunable parameters of the controller, one frozen section per concern (SI units).

Pure: no zenoh, rerun, wall clock or environment. Names are dotted, `section.field`
(`window.balancing_s`); the service's parameter queryable lists `param_values(params)` for a get
and calls `apply_param_update(params, values)` for a set, so a refused set leaves the running
parameters untouched and says why in one line. `values` may be dotted (`{"window.balancing_s":
0.12}`), nested (`{"window": {"balancing_s": 0.12}}`, what `blimp param set window.balancing_s=
0.12` sends) or one of the flat names of the first release (`LEGACY_NAMES`, kept until every
caller has moved).

Reset rules when a set takes effect (`HybridController.set_params`, at the next step):
- window, events: the running window is abandoned and event detection starts from the current
  sticks (the next event opens a window with the new timing); the window count is kept.
- balancing, stabiliser, assist_rate, continuous, turn: every law built from a changed section is
  rebuilt: its integrators, bang-bang state and rate reference start from zero.
- attitude: the filter continues from its estimate with the new time constants.
- vertical, safety: stateless; take effect at once (the FAILSAFE timer keeps running).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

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
    )
    balancing_s: float = Field(
        0.1, ge=0.0, le=2.0, description="T_b: balancing phase at the start of each window, s."
    )
    stabilising_s: float = Field(
        0.1,
        ge=0.0,
        le=2.0,
        description="T_s: stabilising phase after the balancing phase, s. balancing_s + "
        "stabilising_s must equal window_s.",
    )
    hand_back: Literal["repeat", "literal"] = Field(
        "repeat",
        description="When control is handed back: 'repeat' runs windows back to back while any "
        "stick is held (the human has the vehicle alone only with the sticks centred); "
        "'literal' (the paper's words) runs one window per command event, then the sticks alone "
        "until the next event, even while a stick is held.",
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
    )
    pid_in_stabilising_phase: bool = Field(
        True,
        description="Keep the pitch PID running through the stabilising phase (it damps the "
        "swing further); false runs it in the balancing phase only, as the paper states.",
    )
    stabiliser_release_before_end_s: float = Field(
        0.0,
        ge=0.0,
        le=0.5,
        description="Stop the bang-bang this long before the stabilising phase ends, s, so the "
        "torque still lagging in the motors (tau_m ~ 0.05 s) is delivered inside the phase; "
        "0 (the paper) pushes to the end of the phase. At most stabilising_s.",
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
    )
    tremor_filter_s: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Time constant of the low-pass through which a moving stick's extreme and "
        "reversals are judged, s; removes ~75 % of 8-12 Hz tremor, passes 150-300 ms hand "
        "moves (0: raw sticks).",
    )
    settle_s: float = Field(
        0.15,
        gt=0.0,
        le=2.0,
        description="A movement ends when the stick has not moved further for this long, s; "
        "then the stick rests where it settled.",
    )
    drift_time_constant_s: float = Field(
        1.0,
        gt=0.0,
        le=60.0,
        description="A resting stick's reference follows its filtered position with this time "
        "constant, s, so slow drift of the thumb is not mistaken for a command.",
    )
    debounce_s: float = Field(
        0.05,
        ge=0.0,
        le=0.2,
        description="Minimum time between two stick events, s; a change inside it fires when "
        "it ends if it still stands. Button and mode events are never debounced.",
    )


class BalancingParams(_Section):
    """The balancing controller of the windowed laws: pitch (and roll) PID around the command."""

    kp_n_per_rad: float = Field(
        0.6, ge=0.0, le=10.0, description="Kp: horizontal force per rad of pitch error, N/rad."
    )
    ki_n_per_rad_s: float = Field(
        0.3,
        ge=0.0,
        le=10.0,
        description="Ki: force per rad*s of integrated pitch error, N/(rad s).",
    )
    kd_n_s_per_rad: float = Field(
        0.45,
        ge=0.0,
        le=10.0,
        description="Kd: force per rad/s of pitch rate (gyro), N s/rad. At the 0.26 m thruster "
        "lever this is the term that damps the swing.",
    )
    integrator_limit_n: float = Field(
        0.02, ge=0.0, le=1.0, description="Clamp on the integral term's force, N (anti-windup)."
    )
    output_limit_n: float = Field(
        0.06, gt=0.0, le=1.0, description="Clamp on the PID's correction around the command, N."
    )
    planar_authority_fraction: float = Field(
        0.85,
        gt=0.0,
        le=1.0,
        description="Full surge/sway stick commands this fraction of the full planar force; "
        "the rest is headroom for the PID and yaw authority for the stabiliser. MANUAL: 1.",
    )
    theta0_per_surge_rad: float = Field(
        0.157,
        ge=0.0,
        le=0.6,
        description="Balancing target theta0 per unit surge stick, rad: the GT-MAB's balance "
        "pitch for the full-stick force, sin(theta0) = F r2 / (m g r1), F = 0.85 * 0.084 N.",
    )


class StabiliserParams(_Section):
    """The stabilising controller: bang-bang on omega_z (or on its error to a rate request)."""

    deadband_rad_s: float = Field(
        0.01, ge=0.0, le=0.5, description="|omega_z| (anticipated) below which it stops, rad/s."
    )
    hysteresis_rad_s: float = Field(
        0.01,
        ge=0.0,
        le=0.5,
        description="Extra |omega_z| above the deadband needed to start pushing, rad/s; keeps "
        "gyro noise from chattering the bang-bang.",
    )
    u_fraction: float = Field(
        1.0,
        gt=0.0,
        le=1.0,
        description="Bang-bang amplitude u as a fraction of the yaw torque the mixer has left "
        "after the translational command.",
    )
    motor_lag_anticipation_s: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Motor lag tau_m assumed to predict the yaw rate the thrust still in the "
        "motors will add, s (0 switches anticipation off).",
    )


class AssistRateParams(_Section):
    """ASSIST_RATE: the paper's window with the yaw stick as a turn-rate request inside it."""

    max_yaw_rate_rad_s: float = Field(
        0.15,
        gt=0.0,
        le=1.0,
        description="Turn rate r_cmd at full yaw stick, rad/s: what one 100 ms stabilising "
        "phase can take back below 0.05 rad/s when the stick is released.",
    )
    yaw_kp_n_m_s_per_rad: float = Field(
        0.06,
        ge=0.0,
        le=1.0,
        description="Balancing-phase yaw torque per rad/s of (r_cmd - omega_z), N m s/rad, "
        "clamped to the stick's torque; default Iz / 0.1 s.",
    )


class ContinuousParams(_Section):
    """CONTINUOUS: the conventional always-on stabiliser, with its own gains and limits."""

    kp_n_per_rad: float = Field(0.6, ge=0.0, le=10.0, description="Pitch Kp, N/rad.")
    ki_n_per_rad_s: float = Field(0.3, ge=0.0, le=10.0, description="Pitch Ki, N/(rad s).")
    kd_n_s_per_rad: float = Field(0.45, ge=0.0, le=10.0, description="Pitch Kd, N s/rad.")
    integrator_limit_n: float = Field(0.02, ge=0.0, le=1.0, description="Integral clamp, N.")
    output_limit_n: float = Field(0.06, gt=0.0, le=1.0, description="PID correction clamp, N.")
    planar_authority_fraction: float = Field(
        0.85, gt=0.0, le=1.0, description="Full surge/sway stick -> this fraction of full force."
    )
    theta0_per_surge_rad: float = Field(
        0.157, ge=0.0, le=0.6, description="Pitch target per unit surge stick, rad."
    )
    yaw_rate_kp_n_m_s_per_rad: float = Field(
        0.02, ge=0.0, le=1.0, description="Yaw-rate Kp, N m s/rad."
    )
    yaw_rate_ki_n_m_per_rad: float = Field(
        0.01, ge=0.0, le=1.0, description="Yaw-rate Ki, N m/rad."
    )
    max_yaw_rate_rad_s: float = Field(
        0.5,
        gt=0.0,
        le=3.0,
        description="Yaw-rate setpoint at full yaw stick, rad/s (ArduPilot Blimp MAX_VEL_YAW).",
    )


class TurnParams(_Section):
    """ASSIST_TURN (the default): a turn-rate stick map the pilot owns, feedback in the window."""

    max_yaw_rate_rad_s: float = Field(
        0.4,
        gt=0.0,
        le=1.0,
        description="Turn rate requested at full yaw stick, rad/s (ArduPilot Blimp: 0.5; 0.4 "
        "keeps the stop after a release within ~0.6 s at the 0.71 rad/s^2 of surge 0.4).",
    )
    yaw_accel_rad_s2: float = Field(
        0.5,
        gt=0.0,
        le=2.0,
        description="The stick map's rate reference changes at most this fast, rad/s^2: below "
        "the 0.71 rad/s^2 yaw authority at surge 0.4, so feedback keeps headroom.",
    )
    rate_time_constant_s: float = Field(
        0.25,
        gt=0.0,
        le=2.0,
        description="The rate reference approaches the requested rate with this time constant "
        "once within the acceleration limit, s.",
    )
    yaw_drag_fraction: float = Field(
        1.0,
        ge=0.0,
        le=2.0,
        description="Hold torque of the stick map as a fraction of the vehicle's modelled yaw "
        "drag times the reference rate (1: the model's; feedback in the window trims the rest).",
    )
    yaw_kp_n_m_s_per_rad: float = Field(
        0.06,
        ge=0.0,
        le=1.0,
        description="Balancing-phase yaw torque per rad/s of (reference - omega_z), N m s/rad.",
    )
    protect_window: bool = Field(
        True,
        description="No event cuts an ASSIST_TURN window short: a new command takes effect at "
        "once through the stick map (every phase), and its window opens when the running one "
        "ends, so every window keeps its stabilising phase. False: window.protected_s.",
    )
    release_tail_s: float = Field(
        2.5,
        ge=0.0,
        le=5.0,
        description="After the sticks centre, windows continue this long, s: stopping 0.4 "
        "rad/s takes >= 0.56 s at surge 0.4 and the 1.43 s swing needs action over more than "
        "a period (1.5 s left 0.28 deg of swing 3 s after a release, 2.5 s 0.19; 10 seeds).",
    )
    tail_fade_s: float = Field(
        1.5,
        ge=0.0,
        le=5.0,
        description="The last part of the tail over which the automatic action fades to zero, "
        "s (cutting it at once brings the swing back). At most release_tail_s.",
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
    )
    feedback_blend_s: float = Field(
        0.5, ge=0.0, le=2.0,
        description="After a mode is entered its planar feedback (the balancing PID's force) "
        "is blended in from what the previous mode's was over this time, s: the new PID acts "
        "on a swing the old mode left without a step in force (0: at once).",
    )


class VerticalParams(_Section):
    heave_gain: float = Field(
        1.0, ge=0.0, le=1.0, description="Heave stick to vertical force, fraction of authority."
    )
    descent_compensation_n: float = Field(
        0.0,
        ge=0.0,
        le=0.1,
        description="Extra upward force at full surge (scaled by |surge|) to offset the descent "
        "in forward flight, N; 0 leaves altitude to the pilot.",
    )


class AttitudeParams(_Section):
    fused_time_constant_s: float = Field(
        0.2,
        ge=0.0,
        le=30.0,
        description="With a fused attitude: complementary filter time constant, s (0 = raw).",
    )
    tilt_time_constant_s: float = Field(
        0.5,
        ge=0.0,
        le=30.0,
        description="Without a fused attitude: complementary filter time constant on the "
        "accelerometer tilt, s (0 = raw tilt). A gyro bias b offsets the estimate by ~b tau.",
    )


class SafetyParams(_Section):
    pilot_timeout_s: float = Field(
        0.5,
        gt=0.0,
        le=5.0,
        description="A pilot command older than this (or none) puts an armed vehicle in "
        "FAILSAFE, motors neutral, s (PX4: 0.5, ArduPilot: 1.0).",
    )
    failsafe_disarm_s: float = Field(
        5.0,
        gt=0.0,
        le=600.0,
        description="After this long in FAILSAFE the vehicle disarms, s.",
    )
    neutral_tolerance_norm: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Sticks within this of centre count as neutral for arming and resuming.",
    )
    max_step_dt_s: float = Field(
        0.25,
        gt=0.0,
        le=1.0,
        description="A step more than this after the previous IMU sample is a gap: it integrates "
        "nothing and the attitude filter re-seeds from the sample, s (below the service's "
        "0.3 s IMU watchdog).",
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


def apply_param_update(params: ControllerParams, values: dict[str, Any]) -> ControllerParams:
    """`params` with `values` applied and re-validated; ValueError with a one-line reason if not."""
    flat = _flatten(values)
    known = set(dotted_names())
    unknown = sorted(set(flat) - known)
    if unknown:
        raise ValueError(f"unknown parameter(s): {', '.join(unknown)}")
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
