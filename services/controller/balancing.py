"""The balancing controller: a PID on the pitch error that executes the pilot's planar command.

Paper: delta_f_h = -Kp dtheta - Ki integral(dtheta) dt - Kd dtheta_dot, with dtheta = theta -
theta0 from the IMU pitch and dtheta_dot from the gyro pitch rate; theta0 is proportional to the
surge stick (sin(theta) ~ theta, so no vehicle parameter is needed). The correction is added to the
commanded horizontal force. Sway uses the same law on roll: a rightward force under the CB rolls
the blimp left (Mx = -r2 Fy), so the "lean" along the sway axis is -roll, its rate is -p, and the
same gains apply (the vehicle is symmetric, Ix = Iy).
"""

from __future__ import annotations

from dataclasses import dataclass

from services.controller.params import BalancingParams, ContinuousParams


class AxisPid:
    """PID on (error, error rate) with integral clamp, output clamp and conditional integration.

    The output follows the paper's sign: out = -(Kp e + Ki int(e) + Kd e_dot). The derivative is
    the measured rate (a gyro), so target steps cause no derivative kick. The integrator stops
    while the output, or the actuator downstream (`saturated_sign`: the sign of the force the
    actuator could not deliver in full, 0 if it could), is saturated in the direction the error
    would push it further.
    """

    __slots__ = ("kp", "ki", "kd", "integrator_limit", "output_limit", "_integral")

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        integrator_limit: float,
        output_limit: float,
    ) -> None:
        self.kp = kp
        self.ki = ki
        self.kd = kd
        self.integrator_limit = integrator_limit
        self.output_limit = output_limit
        self._integral = 0.0
        """Ki * integral(e) dt, in output units (so a gain change does not jump the output)."""

    @property
    def integral(self) -> float:
        """The integral term's contribution to -output (output units)."""
        return self._integral

    def reset(self) -> None:
        self._integral = 0.0

    def seed(self, output: float, error: float, error_rate: float) -> None:
        """Bumpless transfer: the integral that makes this (error, rate) give `output` now
        (within the integrator clamp), so a mode entered mid-flight continues what the motors
        were getting instead of restarting from its proportional term."""
        lim = self.integrator_limit
        i = -output - (self.kp * error + self.kd * error_rate)
        self._integral = lim if i > lim else (-lim if i < -lim else i)

    def update(
        self, error: float, error_rate: float, dt_s: float, saturated_sign: float = 0.0
    ) -> float:
        """One step; `dt_s` may be 0 (a repeated sample time): then nothing is integrated."""
        lim_i = self.integrator_limit
        lim_o = self.output_limit
        pd = self.kp * error + self.kd * error_rate
        unsat = pd + self._integral
        if dt_s > 0.0 and self.ki > 0.0:
            # Conditional integration: integrate unless the output is already at its limit (or
            # the actuator saturated) and this error would drive it further into the limit.
            # Integrating e moves the output by -Ki e dt.
            pushing_out = (unsat >= lim_o and error > 0.0) or (unsat <= -lim_o and error < 0.0)
            if not pushing_out and not (saturated_sign * error < 0.0):
                i = self._integral + self.ki * error * dt_s
                self._integral = lim_i if i > lim_i else (-lim_i if i < -lim_i else i)
        out = -(pd + self._integral)
        return lim_o if out > lim_o else (-lim_o if out < -lim_o else out)


@dataclass(slots=True)
class BalanceOutput:
    """What the balancing controller produced in one step."""

    delta_fx_n: float
    """Force correction along body x added to the commanded surge force, N."""
    delta_fy_n: float
    """Force correction along body y added to the commanded sway force, N."""
    pitch_target_rad: float
    pitch_error_rad: float
    roll_target_rad: float
    roll_error_rad: float


class BalancingController:
    """Pitch PID for surge and the same law on roll for sway."""

    __slots__ = ("theta0_per_surge_rad", "pitch", "roll")

    def __init__(
        self,
        kp_n_per_rad: float,
        ki_n_per_rad_s: float,
        kd_n_s_per_rad: float,
        integrator_limit_n: float,
        output_limit_n: float,
        theta0_per_surge_rad: float,
    ) -> None:
        self.theta0_per_surge_rad = theta0_per_surge_rad
        self.pitch = AxisPid(
            kp_n_per_rad, ki_n_per_rad_s, kd_n_s_per_rad, integrator_limit_n, output_limit_n
        )
        self.roll = AxisPid(
            kp_n_per_rad, ki_n_per_rad_s, kd_n_s_per_rad, integrator_limit_n, output_limit_n
        )

    @classmethod
    def from_params(cls, p: BalancingParams | ContinuousParams) -> BalancingController:
        return cls(
            p.kp_n_per_rad,
            p.ki_n_per_rad_s,
            p.kd_n_s_per_rad,
            p.integrator_limit_n,
            p.output_limit_n,
            p.theta0_per_surge_rad,
        )

    def reset(self) -> None:
        self.pitch.reset()
        self.roll.reset()

    def retune(self, p: BalancingParams | ContinuousParams) -> None:
        """New gains and limits, integrators kept (they are in output units: no jump)."""
        self.theta0_per_surge_rad = p.theta0_per_surge_rad
        for axis in (self.pitch, self.roll):
            axis.kp, axis.ki, axis.kd = p.kp_n_per_rad, p.ki_n_per_rad_s, p.kd_n_s_per_rad
            axis.integrator_limit, axis.output_limit = p.integrator_limit_n, p.output_limit_n

    def seed(self, surge_norm: float, sway_norm: float, pitch_rad: float, roll_rad: float,
             pitch_rate_rad_s: float, roll_rate_rad_s: float, fx_n: float, fy_n: float) -> None:
        """Integrators that make this state give the corrections (fx_n, fy_n) now."""
        theta0, phi0 = self.targets_rad(surge_norm, sway_norm)
        self.pitch.seed(fx_n, pitch_rad - theta0, pitch_rate_rad_s)
        self.roll.seed(fy_n, -(roll_rad - phi0), -roll_rate_rad_s)

    def targets_rad(self, surge_norm: float, sway_norm: float) -> tuple[float, float]:
        """(theta0, roll target): nose up for forward surge, roll left for rightward sway."""
        return surge_norm * self.theta0_per_surge_rad, -sway_norm * self.theta0_per_surge_rad

    def update(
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
        """One PID step on both axes; `saturated_sign_*` is the sign of the mixer's unmet force."""
        theta0, phi0 = self.targets_rad(surge_norm, sway_norm)
        e_pitch = pitch_rad - theta0
        e_roll = roll_rad - phi0
        dfx = self.pitch.update(e_pitch, pitch_rate_rad_s, dt_s, saturated_sign_x)
        # Lean along +y is -roll: error -e_roll, rate -p.
        dfy = self.roll.update(-e_roll, -roll_rate_rad_s, dt_s, saturated_sign_y)
        return BalanceOutput(dfx, dfy, theta0, e_pitch, phi0, e_roll)

    def idle_output(
        self, surge_norm: float, sway_norm: float, pitch_rad: float, roll_rad: float
    ) -> BalanceOutput:
        """Targets and errors for reporting while the PID is not running (no state change)."""
        theta0, phi0 = self.targets_rad(surge_norm, sway_norm)
        return BalanceOutput(0.0, 0.0, theta0, pitch_rad - theta0, phi0, roll_rad - phi0)
