"""The preemptive window scheduler: BALANCING for T_b, STABILISING for T_s, then back to the human.

Time is the IMU sample time, passed in. A command event opens a window at the event's sample and
abandons any running window (preemption), unless the running window is younger than `protect_s`:
then an event inside its balancing phase is executed by that phase (the window runs on), and one
after it is deferred: the next window opens when the protection ends. `protect_s` = 0 is the
paper's literal preemption. While a command is held (any stick axis away from
neutral) windows follow back to back on the exact T_w grid of the window that opened them, so
forward flight keeps its balancing and yaw never accumulates; with the sticks at neutral the
scheduler goes IDLE when the last window ends. A held non-neutral stick found in IDLE (one that
never crossed the event threshold) also opens a window: a held stick is always under windows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from schemas.common import WindowPhase

TIME_EPS_S = 1e-9
"""Sample times are sums of 10 ms steps; this keeps 0.1 s boundaries from slipping a sample
(the one tolerance of the controller's window and event timing)."""


@dataclass(frozen=True, slots=True)
class SchedulerState:
    """Where the scheduler's clock is after an update: its timing only. What a law sees of the
    window (event, reference, which automatic part runs, fade) is the richer
    `services.controller.interaction.WindowState`, built from this one."""

    phase: WindowPhase
    time_in_window_s: float
    """Time since the current window opened, s (0 when IDLE)."""
    window_count: int
    """Windows opened since start (preemptions and back-to-back repeats included)."""
    opened_at_s: float | None
    """Sample time at which the current window opened, s (None when IDLE)."""
    opened_now: bool
    """A window opened at this sample (by an event or as a back-to-back repeat)."""


class WindowScheduler:
    """State machine of the interaction windows, stepped with explicit sample times."""

    __slots__ = (
        "protect_s",
        "_balancing_s",
        "_window_s",
        "_opened_at_s",
        "_count",
        "_last_t_s",
        "_pending",
    )

    def __init__(self, window_s: float = 0.2, balancing_s: float = 0.1, protect_s: float = 0.0):
        self.protect_s = protect_s
        """A window younger than this is not preempted (see the module)."""
        self._pending = False
        self._balancing_s = 0.0
        self._window_s = 0.0
        self.set_timing(window_s, balancing_s)
        self._opened_at_s: float | None = None
        self._count = 0
        self._last_t_s: float | None = None

    def set_timing(self, window_s: float, balancing_s: float) -> None:
        """Change T_w and T_b; a running window keeps its opening time."""
        if not (window_s > 0.0 and 0.0 <= balancing_s <= window_s):
            raise ValueError(f"need 0 <= balancing_s ({balancing_s}) <= window_s ({window_s})")
        self._window_s = window_s
        self._balancing_s = balancing_s

    @property
    def window_count(self) -> int:
        return self._count

    def reset(self) -> None:
        """Abandon any window (mode change, disarm, failsafe, new time base); the count is kept.

        The last sample time is forgotten too, so samples on a new time base (stamps starting
        again from zero after a driver restart) are not clamped to the old clock's latest.
        """
        self._opened_at_s = None
        self._last_t_s = None
        self._pending = False

    def update(self, t_s: float, command_event: bool, command_active: bool) -> SchedulerState:
        """Advance to sample time `t_s` and return the phase this sample runs in."""
        if self._last_t_s is not None and t_s < self._last_t_s:
            t_s = self._last_t_s  # a sample from the past must not rewind the windows
        self._last_t_s = t_s
        opened_now = False
        if self._opened_at_s is not None:
            elapsed = t_s - self._opened_at_s
            protected = elapsed + TIME_EPS_S < self.protect_s
            if command_event and protected:
                # Inside the balancing phase the running window executes it; later, deferred.
                self._pending = self._pending or elapsed + TIME_EPS_S >= self._balancing_s
                command_event = False
            elif self._pending and not protected:
                command_event = True
            if command_event:
                self._pending = False
        if command_event:
            self._open(t_s)
            opened_now = True
        elif self._opened_at_s is not None:
            elapsed = t_s - self._opened_at_s
            if elapsed + TIME_EPS_S >= self._window_s:
                if command_active:
                    # Back to back on the grid; after a gap (missed samples) skip whole windows.
                    n = math.floor((elapsed + TIME_EPS_S) / self._window_s)
                    self._opened_at_s += n * self._window_s
                    self._count += 1
                    opened_now = True
                else:
                    self._opened_at_s = None
        elif command_active:
            self._open(t_s)
            opened_now = True

        if self._opened_at_s is None:
            return SchedulerState(WindowPhase.IDLE, 0.0, self._count, None, False)
        elapsed = max(t_s - self._opened_at_s, 0.0)
        phase = (
            WindowPhase.BALANCING
            if elapsed + TIME_EPS_S < self._balancing_s
            else WindowPhase.STABILISING
        )
        return SchedulerState(phase, elapsed, self._count, self._opened_at_s, opened_now)

    def _open(self, t_s: float) -> None:
        self._opened_at_s = t_s
        self._count += 1
