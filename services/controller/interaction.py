"""The interaction window as one object: event detection, the scheduler and the per-phase policy.

`InteractionWindow.update(t_s, sticks, forced)` is all a law (or an experiment's metric) needs:
it says whether this sample is a command event, which window phase runs, and what runs in it:
- BALANCING: the balancing PID executes the command (`balancing_active`).
- STABILISING: the stabiliser (`stabilising_active`, false in the last
  `stabiliser_release_before_end_s` of the phase), and the PID if `pid_in_stabilising_phase`.
- IDLE: nothing automatic; the sticks alone, through the law's fixed stick map.
When control is handed back (`window.hand_back`, or the law's own declared policy): 'repeat'
runs windows back to back while any stick is held; 'literal' (the paper, the default) runs one
window per event. A law may ask for a release tail
(`tail_s`): after the sticks centre, windows continue for `tail_s` in either reading, and
`fade` (1 inside windows) falls linearly to 0 over the tail's last `tail_fade_s`, so the
automatic action fades out instead of stopping at once. Pure; time is the sample time passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

from schemas.common import WindowPhase
from services.controller.events import NO_AXES, CommandEventDetector, StickAxes, sticks_active
from services.controller.params import EventParams, WindowParams
from services.controller.windows import TIME_EPS_S, WindowScheduler


@dataclass(frozen=True, slots=True)
class WindowState:
    """The window at one sample: what the pilot did and what the automatic part may do (the
    scheduler's own `SchedulerState` is only its timing; this is what laws and metrics read)."""

    phase: WindowPhase
    time_in_window_s: float
    window_count: int
    opened_now: bool
    """A window opened at this sample (an event, or a back-to-back repeat)."""
    event: bool
    """This sample is a command event (a new intention, a button or a mode change)."""
    event_axes: tuple[bool, bool, bool, bool]
    """Which stick axes (surge, sway, heave, yaw) started or reversed a movement."""
    reference: StickAxes
    """The command being executed (each axis's rest position or its movement's extreme)."""
    balancing_active: bool
    stabilising_active: bool
    in_tail: bool
    """Inside the release tail (sticks centred, windows continuing)."""
    fade: float
    """Weight of the automatic action: 1 in windows, falling to 0 at the tail's end, 0 IDLE."""


IDLE_STATE = WindowState(
    WindowPhase.IDLE, 0.0, 0, False, False, NO_AXES, (0.0, 0.0, 0.0, 0.0), False, False, False, 0.0
)
"""What the unwindowed laws (MANUAL, CONTINUOUS) see."""


class InteractionWindow:
    """Event detection + scheduler + per-phase policy, stepped with explicit sample times."""

    __slots__ = (
        "_events",
        "_scheduler",
        "_window",
        "_tail_s",
        "_tail_fade_s",
        "_centred_at_s",
        "_was_active",
        "_hand_back",
        "_pid_in_stabilising",
    )

    def __init__(
        self,
        window: WindowParams | None = None,
        events: EventParams | None = None,
        tail_s: float = 0.0,
        tail_fade_s: float = 0.0,
    ) -> None:
        window = window or WindowParams()
        self._scheduler = WindowScheduler(window.window_s, window.balancing_s)
        self._events = CommandEventDetector()
        self._window = window
        self._hand_back: str | None = None
        self._pid_in_stabilising: bool | None = None
        self.configure(window, events or EventParams())
        self.set_law_policy(tail_s, tail_fade_s)

    @property
    def window_count(self) -> int:
        return self._scheduler.window_count

    @property
    def reference(self) -> StickAxes:
        return self._events.reference

    def configure(self, window: WindowParams, events: EventParams) -> None:
        """New timing and event rules: any window and movement is abandoned, the count kept."""
        self._events = CommandEventDetector(
            events.threshold_norm,
            events.debounce_s,
            events.tremor_filter_s,
            events.settle_s,
            events.drift_time_constant_s,
        )
        self._scheduler.set_timing(window.window_s, window.balancing_s)
        self._scheduler.reset()
        self._window = window
        self._scheduler.protect_s = window.protected_s
        self._centred_at_s = None
        self._was_active = False

    def set_law_policy(
        self, tail_s: float = 0.0, tail_fade_s: float = 0.0, protect_window: bool = False,
        hand_back: str | None = None, pid_in_stabilising: bool | None = None,
    ) -> None:
        """What the law now flying asks of the window: a release tail (0: none, the paper),
        whether events may cut its windows short (`protect_window`: never; else the first
        `window.protected_s` of each window is protected), and its own hand-back reading and PID
        policy (None: the `window` section's, which is the paper's by default)."""
        self._hand_back = hand_back
        self._pid_in_stabilising = pid_in_stabilising
        self._tail_s = tail_s
        self._tail_fade_s = min(tail_fade_s, tail_s)
        w = self._window
        self._scheduler.protect_s = w.window_s if protect_window else w.protected_s

    def would_fire(self, sticks: StickAxes) -> bool:
        """Whether `sticks` now would be a stick event (no state change)."""
        return self._events.would_fire(sticks)

    def reset(self, reference: StickAxes = (0.0, 0.0, 0.0, 0.0)) -> None:
        """Abandon any window and movement (mode change, failsafe, new parameters)."""
        self._events.reset(reference)
        self._scheduler.reset()
        self._centred_at_s = None
        self._was_active = False

    def update(self, t_s: float, sticks: StickAxes, forced: bool = False) -> WindowState:
        """Advance to sample time `t_s` with the raw sticks; `forced`: a button or mode event."""
        event = self._events.update(t_s, sticks, forced)
        active = sticks_active(sticks)
        if active:
            self._centred_at_s = None
        elif self._was_active:
            self._centred_at_s = t_s
        self._was_active = active
        in_tail = (
            self._centred_at_s is not None and t_s - self._centred_at_s + TIME_EPS_S < self._tail_s
        )
        hand_back = self._window.hand_back if self._hand_back is None else self._hand_back
        repeat = (active and hand_back == "repeat") or in_tail
        s = self._scheduler.update(t_s, event, repeat)
        phase = s.phase
        w = self._window
        pid_through = (w.pid_in_stabilising_phase if self._pid_in_stabilising is None
                       else self._pid_in_stabilising)
        balancing = phase is WindowPhase.BALANCING or (
            phase is WindowPhase.STABILISING and pid_through
        )
        stabilising = phase is WindowPhase.STABILISING and (
            s.time_in_window_s + TIME_EPS_S < w.window_s - w.stabiliser_release_before_end_s
            or w.stabiliser_release_before_end_s <= 0.0
        )
        fade = 0.0 if phase is WindowPhase.IDLE else 1.0
        if fade and self._centred_at_s is not None and self._tail_fade_s > 0.0:
            since = t_s - self._centred_at_s
            start = self._tail_s - self._tail_fade_s
            if since > start:
                fade = max(0.0, 1.0 - (since - start) / self._tail_fade_s)
        return WindowState(
            phase=phase,
            time_in_window_s=s.time_in_window_s,
            window_count=s.window_count,
            opened_now=s.opened_now,
            event=event,
            event_axes=self._events.fired_axes,
            reference=self._events.reference,
            balancing_active=balancing,
            stabilising_active=stabilising,
            in_tail=in_tail,
            fade=fade,
        )
