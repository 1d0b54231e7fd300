"""Command events for a hand on an analog stick: when the pilot shows a new intention.

A person's thumb is never still: the stick moves smoothly to a new position over 150-300 ms,
sweeps, reverses, trembles at 8-12 Hz (~0.02 RMS) and drifts slowly. A rule "an axis moved more
than the threshold from the command that opened the window" fires many times along one smooth
move and on tremor, and each event restarts the window, so the stabilising phase never comes.

Here an event is the start of a movement or a change of its direction, per axis:
- A stick at rest has a reference: where it rested. It starts a movement (an event, at once, on
  the raw stick so the window opens at the sample the pilot moved) when it leaves the reference
  by more than `threshold_norm`.
- While it moves, the furthest point reached in the movement's direction is its extreme
  (judged on the stick low-passed by `tremor_filter_s`, which removes most tremor and passes a
  hand's moves). Going further is the same command (a move, a sweep): no event; the reference
  follows the extreme. Coming back more than `threshold_norm` from the extreme is a reversal: a
  new intention, an event, and a movement the other way.
- A movement ends when the extreme has not grown for `settle_s`; the stick rests where its
  filtered position is, and from then on that rest position follows the filtered stick with
  `drift_time_constant_s`, so slow drift never adds up to an event.
- Buttons and mode changes are forced events. Stick events are debounced: within `debounce_s`
  of the previous event a change is held back and fires at the first sample after the debounce
  if it still stands.
The thrust never waits for any of this: the laws read the raw sticks at every step. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

from services.controller.windows import TIME_EPS_S

StickAxes = tuple[float, float, float, float]
"""(surge, sway, heave, yaw), normalised [-1, 1], FRD conventions of PilotCommand: the axes of
the pilot's one stick type (`services.pilot.inputs.Sticks.axes`), as the law computes on them."""

NEUTRAL_STICKS: StickAxes = (0.0, 0.0, 0.0, 0.0)
NO_AXES: tuple[bool, bool, bool, bool] = (False, False, False, False)
_ACTIVE_EPS_NORM = 1e-6


def sticks_active(sticks: StickAxes) -> bool:
    """Any axis away from neutral (the sticks are already deadbanded, so this is exact)."""
    return any(abs(v) > _ACTIVE_EPS_NORM for v in sticks)


@dataclass(slots=True)
class _Axis:
    reference: float = 0.0
    """Rest position, or the movement's extreme while moving (the command being executed)."""
    filtered: float = 0.0
    direction: float = 0.0
    """+1 / -1 while a movement goes on, 0 at rest."""
    grew_at_s: float = 0.0


class CommandEventDetector:
    """Per-axis movement tracking of the sticks; reports events (see the module)."""

    __slots__ = (
        "threshold_norm",
        "debounce_s",
        "tremor_filter_s",
        "settle_s",
        "drift_time_constant_s",
        "_axes",
        "_last_event_t_s",
        "_last_t_s",
        "_fired_axes",
    )

    def __init__(
        self,
        threshold_norm: float = 0.08,
        debounce_s: float = 0.05,
        tremor_filter_s: float = 0.05,
        settle_s: float = 0.15,
        drift_time_constant_s: float = 1.0,
    ) -> None:
        self.threshold_norm = threshold_norm
        self.debounce_s = debounce_s
        self.tremor_filter_s = tremor_filter_s
        self.settle_s = settle_s
        self.drift_time_constant_s = drift_time_constant_s
        self._axes = [_Axis() for _ in range(4)]
        self._last_event_t_s: float | None = None
        self._last_t_s: float | None = None
        self._fired_axes = NO_AXES

    @property
    def reference(self) -> StickAxes:
        """The command being executed: each axis's rest position or its movement's extreme."""
        a = self._axes
        return (a[0].reference, a[1].reference, a[2].reference, a[3].reference)

    @property
    def fired_axes(self) -> tuple[bool, bool, bool, bool]:
        """Which axes started or reversed a movement at the last update (all False if none)."""
        return self._fired_axes

    def reset(self, reference: StickAxes = NEUTRAL_STICKS) -> None:
        """Forget every movement (mode change, failsafe): each axis rests at `reference`."""
        self._axes = [_Axis(reference=r, filtered=r) for r in reference]
        self._last_event_t_s = None
        self._last_t_s = None
        self._fired_axes = NO_AXES

    def would_fire(self, sticks: StickAxes) -> bool:
        """Whether `sticks` now (no time elapsed) would be a stick event; changes nothing."""
        return any(self._candidates(sticks, 0.0)[0])

    def update(self, t_s: float, sticks: StickAxes, forced: bool = False) -> bool:
        """True when this sample is a command event (forced, or a stick onset / reversal)."""
        last = self._last_t_s
        dt = t_s - last if last is not None and t_s > last else 0.0
        if last is None or t_s > last:
            self._last_t_s = t_s
        fire, filtered = self._candidates(sticks, dt)
        if any(fire) and not forced:
            prev = self._last_event_t_s
            if prev is not None and t_s - prev + TIME_EPS_S < self.debounce_s:
                fire = NO_AXES  # held back; fires after the debounce if it still stands
        for i, axis in enumerate(self._axes):
            x, f = sticks[i], filtered[i]
            axis.filtered = f
            if fire[i] or forced and abs(x - axis.reference) > _ACTIVE_EPS_NORM:
                # A new movement from here (forced: a button restarts every moved axis).
                axis.direction = 1.0 if x > axis.reference else -1.0
                axis.reference = x
                axis.filtered = x
                axis.grew_at_s = t_s
            elif axis.direction != 0.0:
                if (f - axis.reference) * axis.direction > 0.0:
                    axis.reference = f
                    axis.grew_at_s = t_s
                elif t_s - axis.grew_at_s + TIME_EPS_S >= self.settle_s:
                    axis.direction = 0.0
                    axis.reference = f
            elif dt > 0.0:
                axis.reference += (f - axis.reference) * dt / (self.drift_time_constant_s + dt)
        event = forced or any(fire)
        self._fired_axes = fire
        if event:
            self._last_event_t_s = t_s
        return event

    def _candidates(
        self, sticks: StickAxes, dt: float
    ) -> tuple[tuple[bool, bool, bool, bool], tuple[float, float, float, float]]:
        thr = self.threshold_norm
        tau = self.tremor_filter_s
        k = 1.0 if tau <= 0.0 else (dt / (tau + dt) if dt > 0.0 else 0.0)
        fire = [False, False, False, False]
        filt = [0.0, 0.0, 0.0, 0.0]
        for i, axis in enumerate(self._axes):
            x = sticks[i]
            f = axis.filtered + (x - axis.filtered) * k
            filt[i] = f
            if axis.direction == 0.0:
                fire[i] = abs(x - axis.reference) > thr
            else:
                # Reversal: the filtered stick back beyond the threshold, or the raw one twice
                # as far (a stick snapped back fires at once, without the filter's delay;
                # tremor never reaches twice the threshold).
                back_f = (axis.reference - f) * axis.direction
                back_x = (axis.reference - x) * axis.direction
                fire[i] = back_f > thr or back_x > 2.0 * thr
        return (fire[0], fire[1], fire[2], fire[3]), (filt[0], filt[1], filt[2], filt[3])
