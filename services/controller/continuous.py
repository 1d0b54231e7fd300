"""CONTINUOUS mode: a conventional always-on stabiliser, the peer the hybrid controller must beat.

As ArduPilot Blimp's VELOCITY mode or PX4 Stabilized: the sticks are setpoints and the PIDs own
the actuators all the time. Surge/sway stick -> pitch/roll target (the balancing law, run
continuously, around the commanded force); yaw stick -> yaw-rate setpoint, tracked by a PI whose
output is limited to the yaw torque the mixer has left after the translation.
"""

from __future__ import annotations

from services.controller.balancing import AxisPid, BalanceOutput, BalancingController


class ContinuousController:
    """Pitch/roll PID plus yaw-rate PI, active at every step."""

    __slots__ = ("balancing", "yaw_rate", "max_yaw_rate_rad_s")

    def __init__(
        self,
        pitch_kp_n_per_rad: float,
        pitch_ki_n_per_rad_s: float,
        pitch_kd_n_s_per_rad: float,
        integrator_limit_n: float,
        output_limit_n: float,
        theta0_per_surge_rad: float,
        yaw_rate_kp_n_m_s_per_rad: float,
        yaw_rate_ki_n_m_per_rad: float,
        max_yaw_rate_rad_s: float,
    ) -> None:
        self.balancing = BalancingController(
            pitch_kp_n_per_rad,
            pitch_ki_n_per_rad_s,
            pitch_kd_n_s_per_rad,
            integrator_limit_n,
            output_limit_n,
            theta0_per_surge_rad,
        )
        # Limits on the yaw PI are set per step from the mixer's remaining yaw authority.
        self.yaw_rate = AxisPid(
            yaw_rate_kp_n_m_s_per_rad, yaw_rate_ki_n_m_per_rad, 0.0, float("inf"), float("inf")
        )
        self.max_yaw_rate_rad_s = max_yaw_rate_rad_s

    def reset(self) -> None:
        self.balancing.reset()
        self.yaw_rate.reset()

    def update_balance(
        self,
        surge_norm: float,
        sway_norm: float,
        pitch_rad: float,
        roll_rad: float,
        pitch_rate_rad_s: float,
        roll_rate_rad_s: float,
        dt_s: float,
        saturated_sign_x: float = 0.0,
        saturated_sign_y: float = 0.0,
    ) -> BalanceOutput:
        """The pitch/roll part (first, so the mixer knows the translation before yaw)."""
        return self.balancing.update(
            surge_norm,
            sway_norm,
            pitch_rad,
            roll_rad,
            pitch_rate_rad_s,
            roll_rate_rad_s,
            dt_s,
            saturated_sign_x,
            saturated_sign_y,
        )

    def update_yaw(
        self, yaw_norm: float, omega_z_rad_s: float, yaw_authority_n_m: float, dt_s: float
    ) -> tuple[float, float]:
        """(yaw-rate setpoint rad/s, yaw torque N m) within the available authority."""
        setpoint = yaw_norm * self.max_yaw_rate_rad_s
        pid = self.yaw_rate
        pid.output_limit = max(yaw_authority_n_m, 1e-12)
        pid.integrator_limit = pid.output_limit
        mz = pid.update(omega_z_rad_s - setpoint, 0.0, dt_s)
        return setpoint, mz
