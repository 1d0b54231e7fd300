"""Controller status: the mode, the preemptive window and what each controller is doing."""

from __future__ import annotations

from pydantic import Field

from schemas.common import (
    ArmingState,
    FailsafeState,
    Finite,
    Frozen,
    Header,
    Mode,
    NonNegative,
    Norm,
    SessionId,
    WindowPhase,
)


class ControllerStatus(Frozen):
    """Published every control step, alongside the MotorCommand it produced."""

    header: Header
    arming: ArmingState = Field(description="Whether the motors may turn at all.")
    flight_mode: Mode = Field(
        description="The flight mode armed flight runs in (disarmed: the one it arms into).")
    failsafe: FailsafeState = Field(
        FailsafeState.OK,
        description="The failsafe cause (ok: none). Armed in failsafe: motors held neutral.")
    stop: str | None = Field(
        None, max_length=120,
        description="The last stop honoured: who, the action and the reason (none yet: null).")
    internal_faults: int = Field(
        0, ge=0, description="Steps whose demand was non-finite or out of bounds (made neutral).")
    window_phase: WindowPhase
    time_in_window_s: NonNegative = Field(description="Time since the current window opened, s.")
    window_count: int = Field(ge=0, description="Windows opened since start.")
    command_surge_norm: Norm = Field(
        0.0, description="Surge of the command that opened the window."
    )
    command_yaw_norm: Norm = Field(0.0, description="Yaw of the command that opened the window.")
    pitch_rad: Finite = Field(description="Measured pitch, rad (nose up +).")
    pitch_target_rad: Finite = Field(description="Balancing target theta0, rad.")
    pitch_error_rad: Finite = Field(description="pitch - target, rad.")
    omega_z_rad_s: Finite = Field(description="Measured yaw rate, rad/s.")
    omega_y_rad_s: Finite = Field(description="Measured pitch rate, rad/s.")
    stabiliser_torque_n_m: Finite = Field(description="Yaw torque the stabiliser asked for, N m.")
    stabiliser_u_n_m: NonNegative = Field(description="Bang-bang amplitude u available, N m.")
    balance_force_n: Finite = Field(description="Horizontal force the pitch PID added, N.")
    throttle_norm: tuple[Norm, Norm, Norm, Norm, Norm, Norm] = Field(
        description="The six motor outputs sent with this step."
    )
    saturated: bool = Field(description="The mixer could not meet the demand exactly.")
    param_preset: str = Field(
        "paper", max_length=32,
        description="The parameter preset the window settings match ('paper': ASSIST as the "
        "paper states it; 'custom': none), set by `blimp param preset NAME`.")
    pilot_age_s: NonNegative | None = Field(None, description="Age of the latest pilot command, s.")
    step_latency_s: NonNegative | None = Field(
        None, description="Host time from the input's arrival to this output, s."
    )
    pilot_session: SessionId | None = Field(
        None, description="The pilot session (its Header.session) the controller is bound to "
        "while armed: commands of any other session are ignored. None: no pilot holds it.")

    @property
    def armed(self) -> bool:
        """Armed (in failsafe too: then the motors are held neutral)."""
        return self.arming is ArmingState.ARMED

    @property
    def motors_live(self) -> bool:
        """Armed and no failsafe: the motors follow the flight law."""
        return self.armed and self.failsafe is FailsafeState.OK
