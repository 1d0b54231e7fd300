"""What one control step produces: `ControllerStep`, the motor outputs with the status to publish
and the diagnostics experiments and tests read. `STATUS_FIELDS` are the `ControllerStatus`
fields a step fills, derived from the schema (the service adds the rest).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from schemas.common import ArmingState, FailsafeState, Mode, WindowPhase
from schemas.controller import ControllerStatus

Throttle6 = tuple[float, float, float, float, float, float]
NEUTRAL_THROTTLE: Throttle6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

_SERVICE_FIELDS = frozenset({"header", "throttle_norm", "pilot_age_s", "step_latency_s",
                             "pilot_session"})
STATUS_FIELDS: tuple[str, ...] = tuple(
    name for name in ControllerStatus.model_fields if name not in _SERVICE_FIELDS
)
"""The ControllerStatus fields a step fills (the service adds the rest)."""


@dataclass(slots=True)
class ControllerStep:
    """Everything one control step produced: the motor outputs and the status to publish."""

    arming: ArmingState
    flight_mode: Mode
    throttle_norm: Throttle6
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
    param_preset: str = "paper"
    stop: str | None = None
    internal_faults: int = 0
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
    automatic_fx_n: float = 0.0
    """The state-dependent part of the demand (feedback), as the law reports it."""
    automatic_fy_n: float = 0.0
    automatic_mz_n_m: float = 0.0
    rate_setpoint_rad_s: float = 0.0
    in_tail: bool = False
    window_fade: float = 0.0
    dt_s: float = field(default=0.0, compare=False)
    """The interval this step integrated over, s (0 after a gap, a new time base or `imu_lost`)."""
    refused: str | None = None
    """A flight mode refused to be entered at this step: why (the previous one kept flying)."""

    @property
    def armed(self) -> bool:
        """Armed (in failsafe too: then the throttle is neutral)."""
        return self.arming is ArmingState.ARMED

    @property
    def motors_live(self) -> bool:
        """Armed with no failsafe: the throttle is the flight law's."""
        return self.arming is ArmingState.ARMED and self.failsafe is FailsafeState.OK

    def status_fields(self) -> dict[str, Any]:
        """The ControllerStatus fields except header, throttle_norm, pilot_age_s, step_latency_s."""
        return {name: getattr(self, name) for name in STATUS_FIELDS}
