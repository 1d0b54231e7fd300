"""Run-time tunable parameters of the hybrid controller: ranges, units, the paper's defaults.

Pure: no zenoh, rerun, wall clock or environment. The parameter queryable of the controller
service lists `ControllerParams.model_fields` for a get and calls `apply_param_update` for a set,
so a refused set leaves the running parameters untouched and says why in one line.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]

_WINDOW_SUM_TOLERANCE_S = 1e-9


class ControllerParams(BaseModel):
    """Every gain, time and threshold of the controller (SI units, names carry the unit)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    # --- the preemptive interaction window (paper: 200 ms = 100 ms balance + 100 ms stabilise)
    window_s: float = Field(
        0.2,
        gt=0.0,
        le=2.0,
        description="T_w: interaction window, s; the human perception-reaction time (paper: 0.2).",
    )
    balancing_s: float = Field(
        0.1,
        ge=0.0,
        le=2.0,
        description="T_b: balancing phase at the start of each window, s (paper: 0.1).",
    )
    stabilising_s: float = Field(
        0.1,
        ge=0.0,
        le=2.0,
        description="T_s: stabilising phase after the balancing phase, s (paper: 0.1). "
        "balancing_s + stabilising_s must equal window_s.",
    )

    # --- command events
    event_threshold_norm: float = Field(
        0.05,
        gt=0.0,
        le=1.0,
        description="A stick axis moving more than this from the command that opened the "
        "window is a new command event (normalised stick units).",
    )
    event_debounce_s: float = Field(
        0.05,
        ge=0.0,
        le=0.2,
        description="Minimum time between two stick events, s; a change inside it fires when "
        "it ends. Button and mode events are never debounced.",
    )

    # --- balancing controller: pitch PID around the commanded force (also used on roll for sway)
    pitch_kp_n_per_rad: float = Field(
        0.6,
        ge=0.0,
        le=10.0,
        description="Kp: horizontal force per rad of pitch error, N/rad.",
    )
    pitch_ki_n_per_rad_s: float = Field(
        0.3,
        ge=0.0,
        le=10.0,
        description="Ki: horizontal force per rad*s of integrated pitch error, N/(rad s).",
    )
    pitch_kd_n_s_per_rad: float = Field(
        0.45,
        ge=0.0,
        le=10.0,
        description="Kd: horizontal force per rad/s of pitch rate (gyro), N s/rad. At the "
        "0.26 m thruster lever this is the term that damps the swing.",
    )
    pitch_integrator_limit_n: float = Field(
        0.02,
        ge=0.0,
        le=1.0,
        description="Clamp on the integral term's force contribution, N (anti-windup).",
    )
    pitch_output_limit_n: float = Field(
        0.06,
        gt=0.0,
        le=1.0,
        description="Clamp on the PID's force correction around the commanded force, N.",
    )
    planar_authority_fraction: float = Field(
        0.85,
        gt=0.0,
        le=1.0,
        description="ASSIST and CONTINUOUS: full surge/sway stick commands this fraction of the "
        "full planar force; the rest is headroom for the pitch PID (which cannot damp a swing "
        "at a saturated mixer) and yaw authority for the stabiliser. MANUAL always uses 1.",
    )
    theta0_per_surge_rad: float = Field(
        0.157,
        ge=0.0,
        le=0.6,
        description="Balancing target theta0 per unit surge stick, rad (full stick -> this "
        "pitch). Default: the GT-MAB's balance pitch for the full-stick force, sin(theta0) = "
        "F r2 / (m g r1) with F = 0.85 * 0.084 N; a tuning value, no vehicle parameter is "
        "needed (0.185 if planar_authority_fraction is 1).",
    )
    pid_in_stabilising_phase: bool = Field(
        True,
        description="Keep the pitch PID running through the stabilising phase (it damps the "
        "swing further); false runs it in the balancing phase only, as the paper states.",
    )

    # --- stabilising controller: bang-bang on omega_z
    stabiliser_deadband_rad_s: float = Field(
        0.01,
        ge=0.0,
        le=0.5,
        description="|omega_z| (anticipated) below which the stabiliser stops pushing, rad/s.",
    )
    stabiliser_hysteresis_rad_s: float = Field(
        0.01,
        ge=0.0,
        le=0.5,
        description="Extra |omega_z| above the deadband needed to start pushing, rad/s; keeps "
        "gyro noise from chattering the bang-bang.",
    )
    stabiliser_u_fraction: float = Field(
        1.0,
        gt=0.0,
        le=1.0,
        description="Bang-bang amplitude u as a fraction of the yaw torque the mixer has left "
        "after the translational command.",
    )
    stabiliser_release_before_end_s: float = Field(
        0.0,
        ge=0.0,
        le=0.5,
        description="Stop the bang-bang this long before the stabilising phase ends, s, so the "
        "torque still lagging in the motors (tau_m ~ 0.05 s) is delivered inside the phase; "
        "0 (the paper) pushes to the end of the phase. At most stabilising_s.",
    )
    motor_lag_anticipation_s: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Motor lag tau_m the stabiliser assumes to predict the yaw rate the "
        "thrust still in the motors will add, s (0 switches anticipation off).",
    )

    # --- vertical
    heave_gain: float = Field(
        1.0,
        ge=0.0,
        le=1.0,
        description="Heave stick to vertical force, as a fraction of the full vertical authority.",
    )
    descent_compensation_n: float = Field(
        0.0,
        ge=0.0,
        le=0.1,
        description="Extra upward force at full surge (scaled by |surge|) to offset the descent "
        "in forward flight, N; 0 leaves altitude to the pilot.",
    )

    # --- attitude source
    attitude_filter_time_constant_s: float = Field(
        0.2,
        ge=0.0,
        le=30.0,
        description="With a fused attitude: complementary filter time constant blending the "
        "integrated gyro with it, s; removes most of its sample noise (0 = raw fused attitude).",
    )
    tilt_filter_time_constant_s: float = Field(
        0.5,
        ge=0.0,
        le=30.0,
        description="Without a fused attitude: complementary filter time constant blending the "
        "integrated gyro with the accelerometer tilt, s (0 = raw accelerometer tilt). A gyro "
        "bias b offsets the estimate by about b * tau.",
    )

    # --- safety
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
        description="After this long in FAILSAFE the vehicle disarms, so a returning link "
        "needs a deliberate re-arm, s.",
    )
    max_step_dt_s: float = Field(
        0.25,
        gt=0.0,
        le=1.0,
        description="A step more than this after the previous IMU sample is a gap: it integrates "
        "nothing and the attitude filter re-seeds from the sample, s (25 samples at 100 Hz; "
        "below the service's 0.3 s IMU watchdog).",
    )
    neutral_tolerance_norm: float = Field(
        0.05,
        ge=0.0,
        le=0.5,
        description="Sticks within this of centre count as neutral for arming and for "
        "resuming after a failsafe.",
    )

    # --- CONTINUOUS mode: conventional always-on stabiliser
    continuous_pitch_kp_n_per_rad: float = Field(
        0.6, ge=0.0, le=10.0, description="CONTINUOUS pitch Kp, N/rad."
    )
    continuous_pitch_ki_n_per_rad_s: float = Field(
        0.3, ge=0.0, le=10.0, description="CONTINUOUS pitch Ki, N/(rad s)."
    )
    continuous_pitch_kd_n_s_per_rad: float = Field(
        0.45, ge=0.0, le=10.0, description="CONTINUOUS pitch Kd on the gyro pitch rate, N s/rad."
    )
    continuous_yaw_rate_kp_n_m_s_per_rad: float = Field(
        0.02, ge=0.0, le=1.0, description="CONTINUOUS yaw-rate Kp, N m s/rad."
    )
    continuous_yaw_rate_ki_n_m_per_rad: float = Field(
        0.01, ge=0.0, le=1.0, description="CONTINUOUS yaw-rate Ki, N m/rad."
    )
    continuous_max_yaw_rate_rad_s: float = Field(
        0.5,
        gt=0.0,
        le=3.0,
        description="CONTINUOUS yaw-rate setpoint at full yaw stick, rad/s (ArduPilot: 0.5).",
    )

    # --- ASSIST_RATE mode: ASSIST with the yaw stick as a turn-rate request inside the window
    assist_rate_max_yaw_rate_rad_s: float = Field(
        0.15,
        gt=0.0,
        le=1.0,
        description="ASSIST_RATE: turn rate r_cmd at full yaw stick, rad/s; the balancing phase "
        "drives omega_z towards it and the stabilising phase's bang-bang regulates to it. "
        "Default: what one 100 ms stabilising phase can take back to below the 0.05 rad/s "
        "perception threshold when the stick is released (yaw authority ~0.1 rad/s per phase).",
    )
    assist_rate_yaw_kp_n_m_s_per_rad: float = Field(
        0.06,
        ge=0.0,
        le=1.0,
        description="ASSIST_RATE: balancing-phase yaw torque per rad/s of (r_cmd - omega_z), "
        "N m s/rad, clamped to the stick's torque; default Iz / 0.1 s (twice the motor lag).",
    )

    @model_validator(mode="after")
    def _phases_fill_the_window(self) -> ControllerParams:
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


def apply_param_update(params: ControllerParams, values: dict[str, Any]) -> ControllerParams:
    """`params` with `values` applied and re-validated; ValueError with a one-line reason if not."""
    unknown = sorted(set(values) - set(ControllerParams.model_fields))
    if unknown:
        raise ValueError(f"unknown parameter(s): {', '.join(unknown)}")
    merged = {**params.model_dump(), **values}
    try:
        return ControllerParams.model_validate(merged)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "(params)"
        msg = str(first["msg"]).removeprefix("Value error, ")
        reason = f"{loc}: {msg}" if first["loc"] else msg
        raise ValueError(reason) from exc
