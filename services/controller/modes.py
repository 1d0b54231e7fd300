"""The vehicle state machine: arming, the flight mode and the failsafe, kept apart.

The vehicle state is three things (as PX4 keeps arming_state apart from nav_state, and ArduPilot
motors->armed() apart from the flight mode): arming (disarmed | armed), the flight mode (one row
of the flight-mode table; while disarmed, the one it arms into) and the failsafe cause (or OK).
Motors follow the flight law only when armed with no failsafe.

Rules:
- Start disarmed with the initial flight mode selected (ASSIST_TURN by default).
- Arm: a fresh pilot command whose arm button was just pressed (a rising edge, so a button held
  through a disarm cannot re-arm by itself), disarm not held, sticks centred (a throttle-cut
  check), the IMU present and no flight termination latched. Nothing else arms: not a mode
  command, not a recovery, not a stop's end. A press refused (IMU lost) is consumed.
- Disarm: the bound pilot's disarm button, or a stop (`stop`, any ground station, whoever holds
  the vehicle) -> disarmed at once, from any state. A `terminate` stop also latches: every arm
  is refused until the controller restarts.
- Failsafe, one rule for every cause: an armed vehicle whose pilot's latest command is missing
  or older than the timeout (PILOT_LOST), whose IMU is lost (IMU_LOST), or whose step produced a
  non-finite or out-of-bounds demand (INTERNAL) stays armed with its motors neutral, and says
  so. It recovers when the bound pilot sends a fresh command with the sticks centred (and the
  IMU is present): the flight mode is entered again from the measured state. A fresh command
  with a stick deflected keeps the failsafe (the pilot must centre first). After
  `failsafe_disarm_s` in failsafe the vehicle disarms; then only an arm edge arms it.
- Flight-mode requests switch at once while armed (the core enters the new mode and may be
  refused by it: `refuse_switch`), and otherwise select the mode to arm into or resume.

The failsafe reported: IMU_LOST whenever the IMU is lost (disarmed too, so a disarmed vehicle
says why it cannot arm); otherwise the cause of the failsafe in force (OK when none).

Time: the failsafe timer accumulates the forward increments of `t_s` between updates, never a
difference of two absolute stamps, so a new time base (a driver restart: stamps start again from
zero) neither freezes nor shortens it; `reset_time_base` makes the next increment zero.
"""

from __future__ import annotations

from dataclasses import dataclass

from schemas.common import ArmingState, FailsafeState, Mode
from schemas.pilot import PilotCommand
from schemas.stop import StopAction
from services.controller.law_table import DEFAULT_FLIGHT_MODE, FLIGHT_MODES

ARM_MEMORY_SESSIONS = 16
"""Pilot sessions whose arm button is remembered (the most recently heard): more stations than
a vehicle has; a forgotten session's next arm press counts as a press, as a new pilot's does."""

__all__ = ["DEFAULT_FLIGHT_MODE", "FLIGHT_MODES", "ModeMachine", "ModeState", "sticks_neutral"]


@dataclass(slots=True)
class ModeState:
    """Result of one update of the state machine."""

    arming: ArmingState
    flight_mode: Mode
    failsafe: FailsafeState
    changed: bool
    """Arming, the flight mode or the failsafe changed at this update."""
    entered: bool
    """The flight law takes over at this update (armed, a switch, a recovery): enter it."""
    previous_flight_mode: Mode | None
    """The flight mode that was flying until this update (None: the motors were neutral)."""
    pilot_fresh: bool

    @property
    def armed(self) -> bool:
        return self.arming is ArmingState.ARMED

    @property
    def motors_live(self) -> bool:
        """Armed with no failsafe: the flight law flies."""
        return self.arming is ArmingState.ARMED and self.failsafe is FailsafeState.OK


def sticks_neutral(pilot: PilotCommand, tolerance_norm: float) -> bool:
    """All four sticks within `tolerance_norm` of centre."""
    return (
        abs(pilot.surge_norm) <= tolerance_norm
        and abs(pilot.sway_norm) <= tolerance_norm
        and abs(pilot.heave_norm) <= tolerance_norm
        and abs(pilot.yaw_norm) <= tolerance_norm
    )


class ModeMachine:
    """Pure state logic stepped with explicit time, pilot age and IMU presence."""

    __slots__ = (
        "pilot_timeout_s",
        "failsafe_disarm_s",
        "neutral_tolerance_norm",
        "_arming",
        "_flight_mode",
        "_cause",
        "_arm_button_by_session",
        "_failsafe_elapsed_s",
        "_last_t_s",
        "_terminated",
        "_live",
    )

    def __init__(
        self,
        initial_flight_mode: Mode = DEFAULT_FLIGHT_MODE,
        pilot_timeout_s: float = 0.5,
        failsafe_disarm_s: float = 5.0,
        neutral_tolerance_norm: float = 0.05,
    ) -> None:
        if initial_flight_mode not in FLIGHT_MODES:
            raise ValueError(f"initial mode must be a flight mode, not {initial_flight_mode}")
        self.pilot_timeout_s = pilot_timeout_s
        self.failsafe_disarm_s = failsafe_disarm_s
        self.neutral_tolerance_norm = neutral_tolerance_norm
        self._arming = ArmingState.DISARMED
        self._flight_mode = initial_flight_mode
        self._cause = FailsafeState.OK
        self._arm_button_by_session: dict[str | None, bool] = {}
        """Each pilot session's arm button at its previous command: an arm press is an edge
        of one pilot's own button. (One memory for every sender let another station's
        commands, interleaved while nobody holds the vehicle, turn a button held through a
        stop into a fresh press that undid the stop.)"""
        self._failsafe_elapsed_s = 0.0
        self._last_t_s: float | None = None
        self._terminated = False
        self._live = False
        """The flight law flew at the previous update (armed, no failsafe)."""

    @property
    def arming(self) -> ArmingState:
        return self._arming

    @property
    def flight_mode(self) -> Mode:
        return self._flight_mode

    @property
    def failsafe(self) -> FailsafeState:
        return self._cause

    @property
    def terminated(self) -> bool:
        return self._terminated

    @property
    def motors_live(self) -> bool:
        return self._arming is ArmingState.ARMED and self._cause is FailsafeState.OK

    def reset_time_base(self) -> None:
        """The next update's time is on a new clock: it advances the failsafe timer by nothing."""
        self._last_t_s = None

    def stop(self, action: StopAction) -> None:
        """A stop: disarmed at once whatever holds the vehicle; `terminate` also latches."""
        self._arming = ArmingState.DISARMED
        self._cause = FailsafeState.OK
        if action is StopAction.TERMINATE:
            self._terminated = True
        self._live = False

    def internal_fault(self) -> None:
        """The step's demand was unusable: failsafe INTERNAL (armed, neutral) from now on."""
        if self._arming is ArmingState.ARMED and self._cause is FailsafeState.OK:
            self._enter_failsafe(FailsafeState.INTERNAL)
        self._live = False

    def refuse_switch(self, back_to: Mode) -> None:
        """The requested flight mode refused to be entered: `back_to` keeps flying."""
        self._flight_mode = back_to

    def update(
        self,
        t_s: float,
        pilot: PilotCommand | None,
        pilot_age_s: float | None,
        imu_ok: bool = True,
    ) -> ModeState:
        """Advance the machine at `t_s` with the latest pilot command, its age and IMU presence."""
        before = (self._arming, self._flight_mode, self._cause)
        previous_mode = self._flight_mode if self._live else None
        last = self._last_t_s
        elapsed = t_s - last if last is not None and t_s > last else 0.0
        self._last_t_s = t_s
        if self._arming is ArmingState.ARMED and self._cause is not FailsafeState.OK:
            self._failsafe_elapsed_s += elapsed
            if self._failsafe_elapsed_s >= self.failsafe_disarm_s:
                self._disarm()  # not recovered in time: from now on only an arm edge arms
        armed = self._arming is ArmingState.ARMED
        fresh = (
            pilot is not None and pilot_age_s is not None and pilot_age_s <= self.pilot_timeout_s
        )
        if pilot is not None and fresh:
            arm_edge = self._arm_edge(pilot)
            neutral = sticks_neutral(pilot, self.neutral_tolerance_norm)
            request = pilot.mode_request
            if request is not None and request in FLIGHT_MODES:
                self._flight_mode = request
            if pilot.disarm:
                self._disarm()
            elif not armed:
                if arm_edge and neutral and imu_ok and not self._terminated:
                    self._arming = ArmingState.ARMED
                    self._cause = FailsafeState.OK
            elif self._cause is not FailsafeState.OK and neutral and imu_ok:
                self._cause = FailsafeState.OK  # the bound pilot recovers, sticks centred
        elif armed and self._cause is FailsafeState.OK:
            self._enter_failsafe(FailsafeState.PILOT_LOST if imu_ok else FailsafeState.IMU_LOST)
        if self.motors_live and not imu_ok:
            self._enter_failsafe(FailsafeState.IMU_LOST)

        live = self.motors_live
        self._live = live
        if not imu_ok:
            failsafe = FailsafeState.IMU_LOST
        elif self._cause is not FailsafeState.OK and not fresh:
            failsafe = FailsafeState.PILOT_LOST
        else:
            failsafe = self._cause
        after = (self._arming, self._flight_mode, self._cause)
        return ModeState(
            arming=self._arming,
            flight_mode=self._flight_mode,
            failsafe=failsafe,
            changed=after != before,
            entered=live and (previous_mode is None or previous_mode != self._flight_mode),
            previous_flight_mode=previous_mode,
            pilot_fresh=fresh,
        )

    def _arm_edge(self, pilot: PilotCommand) -> bool:
        """Whether this command presses its pilot's arm button (released at its previous)."""
        session = pilot.header.session
        memory = self._arm_button_by_session
        edge = pilot.arm and not memory.pop(session, False)
        memory[session] = pilot.arm  # re-inserted: the newest session is last
        while len(memory) > ARM_MEMORY_SESSIONS:
            del memory[next(iter(memory))]  # the longest-silent session goes first
        return edge

    def _disarm(self) -> None:
        self._arming = ArmingState.DISARMED
        self._cause = FailsafeState.OK
        self._failsafe_elapsed_s = 0.0

    def _enter_failsafe(self, cause: FailsafeState) -> None:
        self._cause = cause
        self._failsafe_elapsed_s = 0.0
