"""MAVLink parameter names (at most 16 characters) for the controller's runtime parameters.

Pure. MAVLink's param_id holds 16 characters and the controller's names are longer
(`stabiliser_release_before_end_s` is 31), so each gets an ArduPilot-style short name here:
a group prefix (WIN_, EVT_, PIT_, STB_, ...) and the quantity. Types and ranges are read from
`ControllerParams`' own field constraints, not repeated here; the controller's queryable stays
the judge of every set (cross-field rules such as balancing_s + stabilising_s = window_s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from annotated_types import Ge, Gt, Le, Lt

from services.controller.params import ControllerParams

MAV_PARAM_TYPE_UINT8 = 1
MAV_PARAM_TYPE_REAL32 = 9
PARAM_ID_MAX_CHARS = 16

SHORT_NAMES: tuple[tuple[str, str], ...] = (
    ("WIN_T", "window_s"),
    ("WIN_BAL_T", "balancing_s"),
    ("WIN_STAB_T", "stabilising_s"),
    ("EVT_THRESH", "event_threshold_norm"),
    ("EVT_DEBOUNCE", "event_debounce_s"),
    ("PIT_KP", "pitch_kp_n_per_rad"),
    ("PIT_KI", "pitch_ki_n_per_rad_s"),
    ("PIT_KD", "pitch_kd_n_s_per_rad"),
    ("PIT_IMAX", "pitch_integrator_limit_n"),
    ("PIT_OUT_MAX", "pitch_output_limit_n"),
    ("PLANAR_AUTH", "planar_authority_fraction"),
    ("PIT_TH0_SURGE", "theta0_per_surge_rad"),
    ("PIT_IN_STAB", "pid_in_stabilising_phase"),
    ("STB_DEADBAND", "stabiliser_deadband_rad_s"),
    ("STB_HYST", "stabiliser_hysteresis_rad_s"),
    ("STB_U_FRAC", "stabiliser_u_fraction"),
    ("STB_RELEASE_T", "stabiliser_release_before_end_s"),
    ("STB_MOT_LAG", "motor_lag_anticipation_s"),
    ("HEAVE_GAIN", "heave_gain"),
    ("DESCENT_COMP", "descent_compensation_n"),
    ("ATT_FILT_TC", "attitude_filter_time_constant_s"),
    ("TILT_FILT_TC", "tilt_filter_time_constant_s"),
    ("FS_PILOT_T", "pilot_timeout_s"),
    ("FS_DISARM_T", "failsafe_disarm_s"),
    ("ARM_NEUTRAL", "neutral_tolerance_norm"),
    ("CONT_PIT_KP", "continuous_pitch_kp_n_per_rad"),
    ("CONT_PIT_KI", "continuous_pitch_ki_n_per_rad_s"),
    ("CONT_PIT_KD", "continuous_pitch_kd_n_s_per_rad"),
    ("CONT_YAW_KP", "continuous_yaw_rate_kp_n_m_s_per_rad"),
    ("CONT_YAW_KI", "continuous_yaw_rate_ki_n_m_per_rad"),
    ("CONT_YAW_MAX", "continuous_max_yaw_rate_rad_s"),
    ("AR_YAW_MAX", "assist_rate_max_yaw_rate_rad_s"),
    ("AR_YAW_KP", "assist_rate_yaw_kp_n_m_s_per_rad"),
)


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

    def check(self, value: float) -> str | None:
        """Why `value` (as a MAVLink float) cannot be this parameter, or None if it may be."""
        if not math.isfinite(value):
            return f"{self.short_name}: {value} is not a finite number"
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
        if self.param_type == MAV_PARAM_TYPE_UINT8:
            return bool(value)
        return float(f"{value:.7g}")

    def to_mavlink(self, value: Any) -> float:
        return float(bool(value)) if self.param_type == MAV_PARAM_TYPE_UINT8 else float(value)


def _spec(short_name: str, name: str) -> ParamSpec:
    field = ControllerParams.model_fields[name]
    if field.annotation is bool:
        return ParamSpec(short_name, name, MAV_PARAM_TYPE_UINT8, 0.0, True, 1.0, True)
    lower = upper = None
    lower_inc = upper_inc = True
    for bound in field.metadata:
        if isinstance(bound, Ge):
            lower, lower_inc = float(bound.ge), True
        elif isinstance(bound, Gt):
            lower, lower_inc = float(bound.gt), False
        elif isinstance(bound, Le):
            upper, upper_inc = float(bound.le), True
        elif isinstance(bound, Lt):
            upper, upper_inc = float(bound.lt), False
    return ParamSpec(short_name, name, MAV_PARAM_TYPE_REAL32, lower, lower_inc, upper, upper_inc)


SPECS: tuple[ParamSpec, ...] = tuple(
    _spec(s, n) for s, n in SHORT_NAMES if n in ControllerParams.model_fields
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


WINDOW_PHASES = ("window_s", "balancing_s", "stabilising_s")


def set_request(spec: ParamSpec, value: float, current: dict[str, Any]) -> dict[str, Any]:
    """The controller values one MAVLink PARAM_SET means.

    MAVLink sets one parameter at a time, but the controller requires balancing_s +
    stabilising_s = window_s; so a set of either phase keeps the window and gives the other
    phase the rest, and a set of the window keeps the balancing phase and gives the
    stabilising phase the rest (refused by the controller if that is negative).
    """
    new = spec.to_controller(value)
    values: dict[str, Any] = {spec.name: new}
    if spec.name in WINDOW_PHASES and all(n in current for n in WINDOW_PHASES):
        window, balancing = float(current["window_s"]), float(current["balancing_s"])
        if spec.name == "balancing_s":
            values["stabilising_s"] = round(window - new, 9)
        elif spec.name == "stabilising_s":
            values["balancing_s"] = round(window - new, 9)
        else:
            values["stabilising_s"] = round(new - balancing, 9)
    return values
