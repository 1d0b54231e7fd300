"""MAVLink parameter names (at most 16 characters) for the controller's runtime parameters.

Pure. MAVLink's param_id holds 16 characters and the controller's names are longer
(`window.stabiliser_release_before_end_s` is 38), so each gets an ArduPilot-style short name:
a group prefix (WIN_, EVT_, PIT_, STB_, ...) and the quantity. Types and ranges are read from
the controller's own parameter declarations (`PARAM_INFO`), not repeated here (a parameter with
named values, `window.hand_back`, is its index: 0, 1, ...); the controller's queryable stays
the judge of every set: the window rule (a phase set alone gives the other phase the rest of
the window) and the lock of `safety.*` while armed are applied there, as for `blimp param set`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from services.controller.params import PARAM_INFO

MAV_PARAM_TYPE_UINT8 = 1
MAV_PARAM_TYPE_REAL32 = 9
PARAM_ID_MAX_CHARS = 16

SHORT_NAMES: tuple[tuple[str, str], ...] = (
    ("WIN_T", "window.window_s"),
    ("WIN_BAL_T", "window.balancing_s"),
    ("WIN_STAB_T", "window.stabilising_s"),
    ("WIN_HAND_BACK", "window.hand_back"),
    ("WIN_PROTECT_T", "window.protected_s"),
    ("WIN_PID_STAB", "window.pid_in_stabilising_phase"),
    ("STB_RELEASE_T", "window.stabiliser_release_before_end_s"),
    ("EVT_THRESH", "events.threshold_norm"),
    ("EVT_TREMOR_T", "events.tremor_filter_s"),
    ("EVT_SETTLE_T", "events.settle_s"),
    ("EVT_DRIFT_TC", "events.drift_time_constant_s"),
    ("EVT_DEBOUNCE", "events.debounce_s"),
    ("PIT_KP", "balancing.kp_n_per_rad"),
    ("PIT_KI", "balancing.ki_n_per_rad_s"),
    ("PIT_KD", "balancing.kd_n_s_per_rad"),
    ("PIT_IMAX", "balancing.integrator_limit_n"),
    ("PIT_OUT_MAX", "balancing.output_limit_n"),
    ("PIT_PLANAR", "balancing.planar_authority_fraction"),
    ("PIT_TH0_SURGE", "balancing.theta0_per_surge_rad"),
    ("STB_DEADBAND", "stabiliser.deadband_rad_s"),
    ("STB_HYST", "stabiliser.hysteresis_rad_s"),
    ("STB_U_FRAC", "stabiliser.u_fraction"),
    ("STB_MOT_LAG", "stabiliser.motor_lag_anticipation_s"),
    ("AR_YAW_MAX", "assist_rate.max_yaw_rate_rad_s"),
    ("AR_YAW_KP", "assist_rate.yaw_kp_n_m_s_per_rad"),
    ("CONT_PIT_KP", "continuous.kp_n_per_rad"),
    ("CONT_PIT_KI", "continuous.ki_n_per_rad_s"),
    ("CONT_PIT_KD", "continuous.kd_n_s_per_rad"),
    ("CONT_PIT_IMAX", "continuous.integrator_limit_n"),
    ("CONT_PIT_OUTMAX", "continuous.output_limit_n"),
    ("CONT_PLANAR", "continuous.planar_authority_fraction"),
    ("CONT_TH0_SURGE", "continuous.theta0_per_surge_rad"),
    ("XFR_YAW_ACC", "transfer.yaw_accel_rad_s2"),
    ("XFR_BLEND_T", "transfer.feedback_blend_s"),
    ("CONT_YAW_KP", "continuous.yaw_rate_kp_n_m_s_per_rad"),
    ("CONT_YAW_KI", "continuous.yaw_rate_ki_n_m_per_rad"),
    ("CONT_YAW_MAX", "continuous.max_yaw_rate_rad_s"),
    ("TURN_YAW_MAX", "turn.max_yaw_rate_rad_s"),
    ("TURN_YAW_ACC", "turn.yaw_accel_rad_s2"),
    ("TURN_RATE_TC", "turn.rate_time_constant_s"),
    ("TURN_YAW_DRAG", "turn.yaw_drag_fraction"),
    ("TURN_YAW_KP", "turn.yaw_kp_n_m_s_per_rad"),
    ("TURN_PROTECT", "turn.protect_window"),
    ("TURN_TAIL_T", "turn.release_tail_s"),
    ("TURN_FADE_T", "turn.tail_fade_s"),
    ("TURN_EXPO", "turn.expo"),
    ("TURN_SHAPING", "turn.shaping"),
    ("TURN_PLANAR", "turn.planar_authority_fraction"),
    ("TURN_HAND_BACK", "turn.hand_back"),
    ("TURN_TAIL_BAL", "turn.tail_balance"),
    ("TURN_DEFLECT", "turn.deflected_yaw_norm"),
    ("TURN_OPPOSE", "turn.opposing_torque_fraction"),
    ("TURN_KD", "turn.pitch_kd_n_s_per_rad"),
    ("TURN_TAIL_KD", "turn.tail_kd_n_s_per_rad"),
    ("HEAVE_GAIN", "vertical.heave_gain"),
    ("DESCENT_COMP", "vertical.descent_compensation_n"),
    ("ATT_FUSED_TC", "attitude.fused_time_constant_s"),
    ("ATT_TILT_TC", "attitude.tilt_time_constant_s"),
    ("FS_PILOT_T", "safety.pilot_timeout_s"),
    ("FS_DISARM_T", "safety.failsafe_disarm_s"),
    ("ARM_NEUTRAL", "safety.neutral_tolerance_norm"),
    ("STEP_DT_MAX", "safety.max_step_dt_s"),
)
"""MAVLink short name -> the controller's dotted parameter name (section.field)."""


@dataclass(frozen=True)
class ParamSpec:
    short_name: str
    name: str
    """The controller's parameter name."""
    param_type: int
    """MAV_PARAM_TYPE: REAL32 for floats, UINT8 for booleans (C-cast encoding: 0.0 / 1.0)."""
    lower: float | None
    lower_inclusive: bool
    upper: float | None
    upper_inclusive: bool
    choices: tuple[str, ...] = ()
    """For a parameter with named values: MAVLink carries the index (UINT8)."""

    def check(self, value: float) -> str | None:
        """Why `value` (as a MAVLink float) cannot be this parameter, or None if it may be."""
        if not math.isfinite(value):
            return f"{self.short_name}: {value} is not a finite number"
        if self.choices:
            options = ", ".join(f"{i} {c}" for i, c in enumerate(self.choices))
            ok = value == int(value) and 0 <= value < len(self.choices)
            return None if ok else f"{self.short_name}: use {options}"
        if self.param_type == MAV_PARAM_TYPE_UINT8:
            return None if value in (0.0, 1.0) else f"{self.short_name}: use 0 or 1"
        if self.lower is not None and (value < self.lower or (
                not self.lower_inclusive and value == self.lower)):
            op = ">=" if self.lower_inclusive else ">"
            return f"{self.short_name}: {value:g} out of range (must be {op} {self.lower:g})"
        if self.upper is not None and (value > self.upper or (
                not self.upper_inclusive and value == self.upper)):
            op = "<=" if self.upper_inclusive else "<"
            return f"{self.short_name}: {value:g} out of range (must be {op} {self.upper:g})"
        return None

    def to_controller(self, value: float) -> Any:
        """The controller's value for a MAVLink float: MAVLink carries float32, so 0.12 arrives
        as 0.11999999731...; 7 significant digits give back the decimal the operator typed."""
        if self.choices:
            return self.choices[int(value)]
        if self.param_type == MAV_PARAM_TYPE_UINT8:
            return bool(value)
        return float(f"{value:.7g}")

    def to_mavlink(self, value: Any) -> float:
        if self.choices:
            return float(self.choices.index(value))
        return float(bool(value)) if self.param_type == MAV_PARAM_TYPE_UINT8 else float(value)


def _spec(short_name: str, name: str) -> ParamSpec:
    info = PARAM_INFO[name]
    if info.choices:
        return ParamSpec(short_name, name, MAV_PARAM_TYPE_UINT8, 0.0, True,
                         float(len(info.choices) - 1), True, info.choices)
    if info.is_bool:
        return ParamSpec(short_name, name, MAV_PARAM_TYPE_UINT8, 0.0, True, 1.0, True)
    return ParamSpec(short_name, name, MAV_PARAM_TYPE_REAL32, info.lower, info.lower_inclusive,
                     info.upper, info.upper_inclusive)


SPECS: tuple[ParamSpec, ...] = tuple(
    _spec(s, n) for s, n in SHORT_NAMES if n in PARAM_INFO
)
BY_SHORT = {s.short_name: s for s in SPECS}
BY_NAME = {s.name: s for s in SPECS}


@dataclass(frozen=True)
class ParamTable:
    """The parameters one controller offers, in a stable MAVLink index order."""

    specs: tuple[ParamSpec, ...]
    unmapped: tuple[str, ...]
    """Controller parameters with no short name (not offered over MAVLink)."""

    @classmethod
    def for_values(cls, values: dict[str, Any]) -> ParamTable:
        """The table for a controller that reported `values` (its parameter names)."""
        specs = tuple(s for s in SPECS if s.name in values)
        unmapped = tuple(sorted(n for n in values if n not in BY_NAME))
        return cls(specs, unmapped)

    @property
    def count(self) -> int:
        return len(self.specs)

    def index_of(self, short_name: str) -> int | None:
        for i, spec in enumerate(self.specs):
            if spec.short_name == short_name:
                return i
        return None

    def lookup(self, short_name: str, index: int) -> tuple[int, ParamSpec] | None:
        """PARAM_REQUEST_READ's rule: index -1 means look up by name."""
        if index >= 0:
            return (index, self.specs[index]) if index < len(self.specs) else None
        i = self.index_of(short_name)
        return None if i is None else (i, self.specs[i])


def set_request(spec: ParamSpec, value: float) -> dict[str, Any]:
    """The controller values one MAVLink PARAM_SET means: that one parameter, as the controller
    takes it. Whatever else the set implies (the other window phase) is the controller's one
    window rule, applied by its queryable; the bridge echoes every value that changed."""
    return {spec.name: spec.to_controller(value)}
