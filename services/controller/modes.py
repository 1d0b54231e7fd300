"""The mode state machine: arming, disarming, flight-mode requests, pilot- and IMU-lost failsafes.

Rules (motors are neutral in DISARMED and FAILSAFE):
- Start DISARMED with the initial flight mode selected (ASSIST_TURN by default). A mode request
  while disarmed only changes the selection.
- Arm: a fresh pilot command whose arm button was just pressed (a rising edge, so a button held
  through a disarm or a failsafe cannot re-arm by itself), disarm not held, sticks neutral (a
  throttle-cut check), and the IMU present -> the selected flight mode. A press while the IMU is
  lost is refused (and consumed: holding it until the IMU returns does not arm).
- Disarm: the disarm button (or a DISARMED mode request) -> DISARMED at once, from any mode; it
  wins over arm when both are held.
- Pilot lost: an armed vehicle whose latest pilot command is missing or older than the timeout ->
  FAILSAFE (PILOT_LOST).
- IMU lost (`imu_ok=False`: the service's watchdog saw no valid IMU sample for its timeout): an
  armed vehicle -> FAILSAFE (IMU_LOST). No attitude, no rates: nothing to fly on.
- Recovery, one rule for both: only while the IMU is present, a fresh pilot command with the
  sticks neutral resumes the previous flight mode; a fresh command with a stick deflected keeps
  FAILSAFE (the pilot must centre first, so the vehicle never lurches into a stale deflection).
  After `failsafe_disarm_s` in FAILSAFE, whatever its cause, the vehicle disarms.
- Flight-mode requests (MANUAL, ASSIST, ASSIST_RATE, ASSIST_TURN, CONTINUOUS) switch at once
  while armed, and while in FAILSAFE select the mode it resumes; FAILSAFE cannot be requested.

The failsafe state reported: IMU_LOST whenever the IMU is lost (in any mode, so a disarmed
vehicle says why it cannot arm); otherwise, in FAILSAFE, PILOT_LOST while the pilot's commands
are stale, else the cause that started this failsafe (it lasts until the sticks are centred).

Time: the FAILSAFE timer accumulates the forward increments of `t_s` between updates, never a
difference of two absolute stamps, so a new time base (a driver restart: stamps start again from
zero) neither freezes nor shortens it; `reset_time_base` makes the next increment zero.
"""

from __future__ import annotations

from dataclasses import dataclass

from schemas.common import FailsafeState, Mode
from schemas.pilot import PilotCommand

FLIGHT_MODES = frozenset(
    {Mode.MANUAL, Mode.ASSIST, Mode.ASSIST_RATE, Mode.ASSIST_TURN, Mode.CONTINUOUS}
)
DEFAULT_FLIGHT_MODE = Mode.ASSIST_TURN
"""The flight mode selected at start: the assisted law a person can turn with (laws/)."""


@dataclass(slots=True)
class ModeState:
    """Result of one update of the mode machine."""

    mode: Mode
    flight_mode: Mode
    """The flight mode armed flight runs (or will resume) in."""
    armed: bool
    """Motors may turn: true only in a flight mode."""
    failsafe: FailsafeState
    changed: bool
    """The mode (or the flight mode) changed at this update."""
    pilot_fresh: bool


def sticks_neutral(pilot: PilotCommand, tolerance_norm: float) -> bool:
    """All four sticks within `tolerance_norm` of centre."""
    return (
        abs(pilot.surge_norm) <= tolerance_norm
        and abs(pilot.sway_norm) <= tolerance_norm
        and abs(pilot.heave_norm) <= tolerance_norm
        and abs(pilot.yaw_norm) <= tolerance_norm
    )


class ModeMachine:
    """Pure mode logic stepped with explicit time, pilot age and IMU presence."""

    __slots__ = (
        "pilot_timeout_s",
        "failsafe_disarm_s",
        "neutral_tolerance_norm",
        "_mode",
        "_flight_mode",
        "_prev_arm_button",
        "_failsafe_elapsed_s",
        "_failsafe_cause",
        "_last_t_s",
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
        self._mode = Mode.DISARMED
        self._flight_mode = initial_flight_mode
        self._prev_arm_button = False
        self._failsafe_elapsed_s = 0.0
        self._failsafe_cause = FailsafeState.OK
        self._last_t_s: float | None = None

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def flight_mode(self) -> Mode:
        return self._flight_mode

    def reset_time_base(self) -> None:
        """The next update's time is on a new clock: it advances the FAILSAFE timer by nothing."""
        self._last_t_s = None

    def update(
        self,
        t_s: float,
        pilot: PilotCommand | None,
        pilot_age_s: float | None,
        imu_ok: bool = True,
    ) -> ModeState:
        """Advance the machine at `t_s` with the latest pilot command, its age and IMU presence."""
        before = (self._mode, self._flight_mode)
        last = self._last_t_s
        elapsed = t_s - last if last is not None and t_s > last else 0.0
        self._last_t_s = t_s
        if self._mode is Mode.FAILSAFE:
            self._failsafe_elapsed_s += elapsed
        fresh = (
            pilot is not None and pilot_age_s is not None and pilot_age_s <= self.pilot_timeout_s
        )
        if pilot is not None and fresh:
            arm_edge = pilot.arm and not self._prev_arm_button
            self._prev_arm_button = pilot.arm
            request = pilot.mode_request
            if pilot.disarm or request is Mode.DISARMED:
                self._mode = Mode.DISARMED
            else:
                if request is not None and request in FLIGHT_MODES:
                    self._flight_mode = request
                neutral = sticks_neutral(pilot, self.neutral_tolerance_norm)
                if self._mode is Mode.DISARMED:
                    if arm_edge and neutral and imu_ok:
                        self._mode = self._flight_mode
                elif self._mode is Mode.FAILSAFE:
                    if neutral and imu_ok:
                        self._mode = self._flight_mode
                    elif self._failsafe_elapsed_s >= self.failsafe_disarm_s:
                        self._mode = Mode.DISARMED
                elif imu_ok:
                    self._mode = self._flight_mode
                else:
                    self._enter_failsafe(FailsafeState.IMU_LOST)
        elif self._mode is Mode.FAILSAFE:
            if self._failsafe_elapsed_s >= self.failsafe_disarm_s:
                self._mode = Mode.DISARMED
        elif self._mode is not Mode.DISARMED:
            self._enter_failsafe(FailsafeState.PILOT_LOST if imu_ok else FailsafeState.IMU_LOST)

        mode = self._mode
        if not imu_ok:
            failsafe = FailsafeState.IMU_LOST
        elif mode is not Mode.FAILSAFE:
            failsafe = FailsafeState.OK
        elif not fresh:
            failsafe = FailsafeState.PILOT_LOST
        else:
            failsafe = self._failsafe_cause
        return ModeState(
            mode=mode,
            flight_mode=self._flight_mode,
            armed=mode in FLIGHT_MODES,
            failsafe=failsafe,
            changed=(mode, self._flight_mode) != before,
            pilot_fresh=fresh,
        )

    def _enter_failsafe(self, cause: FailsafeState) -> None:
        self._mode = Mode.FAILSAFE
        self._failsafe_cause = cause
        self._failsafe_elapsed_s = 0.0
