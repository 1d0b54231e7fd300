"""Flight laws: one file per law behind one small interface.

A law turns the sticks and the measured state of one step into a body demand:
`law.demand(context) -> Demand`. The controller core does everything around it (attitude, mode
machine, the interaction window, the mixer, anti-windup); a law only decides forces and torque.
Each law is built from its own frozen parameter sections and the mixer (for authorities), and
`reset()` forgets its state (integrators, bang-bang, references) on a mode change or failsafe.

| mode        | file            | what the sticks mean                                          |
|-------------|-----------------|---------------------------------------------------------------|
| MANUAL      | manual.py       | forces and torque straight, full authority                     |
| ASSIST      | assist.py       | the paper: PID then bang-bang inside each window               |
| ASSIST_RATE | assist_rate.py  | ASSIST with yaw as a turn-rate request inside the window       |
| ASSIST_TURN | assist_turn.py  | the default: a turn-rate stick map, feedback in windows, tail  |
| CONTINUOUS  | continuous.py   | conventional always-on pitch and yaw-rate loops                |
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from services.controller.events import StickAxes
from services.controller.interaction import WindowState

if TYPE_CHECKING:
    from services.controller.balancing import BalanceOutput, BalancingController


@dataclass(frozen=True, slots=True)
class LawContext:
    """Everything a law may use at one step (all measured values are this sample's)."""

    t_s: float
    dt_s: float
    """Interval to integrate over, s (0 for a repeated stamp or after a gap)."""
    sticks: StickAxes
    """The raw sticks (surge, sway, heave, yaw): the thrust follows them at once."""
    roll_rad: float
    pitch_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float
    window: WindowState
    fz_n: float
    """The vertical demand from the heave stick (common to every law)."""
    saturated_sign_x: float
    """Sign of the planar force the mixer could not deliver at the previous step (0: none)."""
    saturated_sign_y: float
    pending_yaw_rate_rad_s: float
    """Yaw rate the torque still lagging in the motors will add (the stabiliser anticipates)."""
    lagging_mz_n_m: float
    """The yaw torque the motors are delivering now, by the lag model, N m."""


@dataclass(frozen=True, slots=True)
class Demand:
    """A law's body demand and what it reports about itself."""

    fx_n: float
    fy_n: float
    fz_n: float
    mz_n_m: float
    pitch_target_rad: float = 0.0
    pitch_error_rad: float = 0.0
    balance_force_n: float = 0.0
    """The balancing PID's force correction along x, N (0 when it does not run)."""
    stabiliser_torque_n_m: float = 0.0
    """The bang-bang's torque command, N m (0 when it does not push)."""
    stabiliser_active: bool = False
    automatic_mz_n_m: float = 0.0
    """The part of mz that depends on the measured state (not the sticks alone), N m."""
    automatic_fx_n: float = 0.0
    automatic_fy_n: float = 0.0
    rate_setpoint_rad_s: float = 0.0
    """The yaw rate the law aims at, rad/s (0 for laws without one)."""


def balance_step(pid: BalancingController, ctx: LawContext, surge: float,
                 sway: float) -> BalanceOutput:
    """One step of the balancing PID on this context's attitude, rates and saturation."""
    return pid.update(surge, sway, ctx.pitch_rad, ctx.roll_rad, ctx.pitch_rate_rad_s,
                      ctx.roll_rate_rad_s, ctx.dt_s, ctx.saturated_sign_x, ctx.saturated_sign_y)


def windowed_balance(pid: BalancingController, ctx: LawContext, window: WindowState,
                     surge: float, sway: float) -> BalanceOutput:
    """The balancing PID inside a window: an axis's integrator restarts on that axis's own
    command event; the PID runs while the window's phase policy says so, else its idle output
    (the trim the sticks imply, no feedback)."""
    if window.event_axes[0]:
        pid.pitch.reset()
    if window.event_axes[1]:
        pid.roll.reset()
    if window.balancing_active:
        return balance_step(pid, ctx, surge, sway)
    return pid.idle_output(surge, sway, ctx.pitch_rad, ctx.roll_rad)


class FlightLaw(Protocol):
    windowed: bool
    """Runs inside the interaction window (the core steps the window for it)."""
    release_tail_s: float
    tail_fade_s: float
    protect_window: bool
    """No event cuts this law's windows short (its stick map runs in every phase)."""

    def reset(self) -> None: ...

    def demand(self, ctx: LawContext) -> Demand: ...

    def integrators(self) -> dict[str, float]:
        """The law's integrator states by name (for tests and diagnostics)."""
        ...
