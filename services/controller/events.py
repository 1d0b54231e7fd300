"""Command event detection: when the pilot's input changes enough to count as a new command.

The sticks arrive already deadbanded by the pilot side. An event is any axis moving more than the
threshold from the command that opened the current window, or a forced event (button, mode
change). Stick events are debounced: within `debounce_s` of the previous event a change is held
back, and fires at the first sample after the debounce if it still stands (nothing is lost).
"""

from __future__ import annotations

Sticks = tuple[float, float, float, float]
"""(surge, sway, heave, yaw), normalised [-1, 1], FRD conventions of PilotCommand."""

NEUTRAL_STICKS: Sticks = (0.0, 0.0, 0.0, 0.0)
_ACTIVE_EPS_NORM = 1e-6
_TIME_EPS_S = 1e-9


def sticks_active(sticks: Sticks) -> bool:
    """Any axis away from neutral (the sticks are already deadbanded, so this is exact)."""
    return any(abs(v) > _ACTIVE_EPS_NORM for v in sticks)


class CommandEventDetector:
    """Compares the sticks with the reference command and reports events."""

    __slots__ = ("threshold_norm", "debounce_s", "_reference", "_last_event_t_s")

    def __init__(self, threshold_norm: float = 0.05, debounce_s: float = 0.05) -> None:
        self.threshold_norm = threshold_norm
        self.debounce_s = debounce_s
        self._reference: Sticks = NEUTRAL_STICKS
        self._last_event_t_s: float | None = None

    @property
    def reference(self) -> Sticks:
        """The command that opened the current window (neutral after a reset)."""
        return self._reference

    def reset(self, reference: Sticks = NEUTRAL_STICKS) -> None:
        """Forget the reference (mode change, failsafe) and the debounce timer."""
        self._reference = reference
        self._last_event_t_s = None

    def update(self, t_s: float, sticks: Sticks, forced: bool = False) -> bool:
        """True when this sample is a command event; the reference becomes `sticks` then."""
        if not forced:
            ref = self._reference
            moved = (
                abs(sticks[0] - ref[0]) > self.threshold_norm
                or abs(sticks[1] - ref[1]) > self.threshold_norm
                or abs(sticks[2] - ref[2]) > self.threshold_norm
                or abs(sticks[3] - ref[3]) > self.threshold_norm
            )
            if not moved:
                return False
            last = self._last_event_t_s
            if last is not None and t_s - last + _TIME_EPS_S < self.debounce_s:
                return False
        self._reference = sticks
        self._last_event_t_s = t_s
        return True
