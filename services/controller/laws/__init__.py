"""Flight modes: one file per mode behind one lifecycle.

Each file exposes `LAW`, a class built as `LAW(params, mixer, vehicle)` that implements
`FlightMode`: `enter(entry)` (may refuse with a reason; seeds its own state from the measured
state: rate references from the measured yaw rate, integrators from what the motors were
getting), `configure(params)` (new gains, state kept: a live parameter set never restarts a law),
`demand(context) -> Demand` (one step) and `exit()`. The controller core does everything around
it (attitude, arming and failsafe, the interaction window, the mixer, anti-windup); a mode only
decides forces and torque. Which file flies which mode, with which parameter sections, is the
flight-mode table (schemas/flight_modes.py; services/controller/law_table.py loads it).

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

from schemas.common import WindowPhase
from services.controller.balancing import BalanceOutput
from services.controller.events import StickAxes
from services.controller.interaction import WindowState

if TYPE_CHECKING:
    from services.common.vehicle import VehicleParams
    from services.controller.balancing import BalancingController
    from services.controller.mixer import Mixer
    from services.controller.params import ControllerParams


@dataclass(frozen=True, slots=True)
class EntryState:
    """What a mode is entered from: the measured state and what the motors were getting."""

    sticks: StickAxes
    roll_rad: float
    pitch_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float
    delivered_fx_n: float
    """The planar force and yaw torque the mixer delivered at the previous step (0: neutral)."""
    delivered_fy_n: float
    delivered_mz_n_m: float
    feedback_fx_n: float
    """The previous mode's balancing correction in that force (0 from neutral or MANUAL)."""
    feedback_fy_n: float
    from_neutral: bool = False
    """The motors were neutral until now (arming, a failsafe recovery; the sticks are centred
    then), rather than flown by another mode."""


def join_rate(reference_rad_s: float, target_rad_s: float, accel_rad_s2: float,
              dt_s: float) -> float:
    """A rate reference moved towards `target` by at most accel * dt (a bumpless join)."""
    step = accel_rad_s2 * dt_s
    delta = target_rad_s - reference_rad_s
    return target_rad_s if abs(delta) <= step else reference_rad_s + (step if delta > 0 else -step)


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
    idle = pid.idle_output(surge, sway, ctx.pitch_rad, ctx.roll_rad)
    if window.phase is WindowPhase.STABILISING:
        # The paper's PID runs in the balancing phase only; through the stabilising phase its
        # trim (the integral, in force units) is held, so the planar force does not step down
        # at 100 ms (a seeded trim carries a mode switch's force; dropping it was a bump).
        return BalanceOutput(pid.pitch.integral, pid.roll.integral, idle.pitch_target_rad,
                             idle.pitch_error_rad, idle.roll_target_rad, idle.roll_error_rad)
    return idle


class FlightMode(Protocol):
    """The lifecycle every mode file's `LAW` implements."""

    windowed: bool
    """Runs inside the interaction window (the core steps the window for it)."""
    release_tail_s: float
    tail_fade_s: float
    protect_window: bool
    """No event cuts this law's windows short (its stick map runs in every phase)."""
    hand_back: str | None
    """The law's own hand-back reading ('repeat' | 'literal'; None: the `window` section's)."""
    pid_in_stabilising: bool | None
    """The balancing PID through the stabilising phase (None: the `window` section's)."""

    def __init__(self, params: ControllerParams, mixer: Mixer,
                 vehicle: VehicleParams) -> None: ...

    def enter(self, entry: EntryState) -> str | None:
        """Take over from `entry`; None, or the reason the mode refuses (then it is not
        entered and the previous one keeps flying)."""
        ...

    def configure(self, params: ControllerParams) -> None:
        """New gains and limits; the state (integrators, references) is kept."""
        ...

    def demand(self, ctx: LawContext) -> Demand: ...

    def exit(self) -> None:
        """The mode stops flying (a switch, a disarm, a failsafe)."""
        ...

    def integrators(self) -> dict[str, float]:
        """The law's integrator states by name (for tests and diagnostics)."""
        ...
