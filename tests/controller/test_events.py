"""Command events for a hand: onsets and reversals, not tremor, drift or the course of one move.

The hand is tests/controller/sticks.py (second-order lag, 8-12 Hz tremor, drift, 50 Hz, seeded),
independent of the detector under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from schemas.common import WindowPhase
from services.controller.events import CommandEventDetector, sticks_active
from services.controller.interaction import InteractionWindow
from services.controller.params import ControllerParams
from tests.controller.sticks import Hand, random_decisions, stick_signal

P = ControllerParams()
SEEDS = range(10)


def events_of(t: np.ndarray, x: np.ndarray, axis: int = 0) -> list[float]:
    d = CommandEventDetector(
        P.events.threshold_norm,
        P.events.debounce_s,
        P.events.tremor_filter_s,
        P.events.settle_s,
        P.events.drift_time_constant_s,
    )
    out = []
    for k in range(len(t)):
        s = [0.0, 0.0, 0.0, 0.0]
        s[axis] = float(x[k])
        if d.update(float(t[k]), tuple(s)):  # type: ignore[arg-type]
            out.append(float(t[k]))
    return out


# --- simple signals ---------------------------------------------------------------------------


def test_a_step_fires_at_once_and_only_once():
    d = CommandEventDetector(threshold_norm=0.08, debounce_s=0.0)
    assert not d.update(0.0, (0.05, 0.0, 0.0, 0.0))
    assert d.update(0.02, (0.5, 0.0, 0.0, 0.0))
    assert d.fired_axes == (True, False, False, False)
    assert not any(d.update(0.02 * k, (0.5, 0.0, 0.0, 0.0)) for k in range(2, 50))
    assert d.reference[0] == pytest.approx(0.5)


@pytest.mark.parametrize("axis", range(4))
def test_every_axis_counts(axis):
    d = CommandEventDetector(0.08, 0.0)
    s = [0.0] * 4
    s[axis] = -0.5
    assert d.update(0.0, tuple(s))  # type: ignore[arg-type]
    assert d.fired_axes[axis] and sum(d.fired_axes) == 1


def test_a_sweep_is_one_command_and_its_reversal_another():
    d = CommandEventDetector(threshold_norm=0.08, debounce_s=0.0, tremor_filter_s=0.05)
    fired = [d.update(0.02 * k, (min(0.02 * k, 0.8), 0.0, 0.0, 0.0)) for k in range(1, 41)]
    assert sum(fired) == 1  # 0 -> 0.8 over 0.8 s: the onset only
    back = [d.update(0.8 + 0.02 * k, (0.8 - 0.04 * k, 0.0, 0.0, 0.0)) for k in range(1, 20)]
    assert sum(back) == 1  # turning back is a new intention, once


def test_a_snapped_back_stick_fires_at_once():
    d = CommandEventDetector(threshold_norm=0.08, debounce_s=0.0)
    d.update(0.0, (0.8, 0.0, 0.0, 0.0))
    assert d.update(0.02, (0.0, 0.0, 0.0, 0.0))


def test_slow_drift_of_a_resting_stick_is_absorbed():
    d = CommandEventDetector(threshold_norm=0.08, debounce_s=0.0, drift_time_constant_s=1.0)
    d.update(0.0, (0.5, 0.0, 0.0, 0.0))
    # 0.02 per second of creep for 10 s (0.2 in all): never a new command.
    fired = [d.update(0.02 * k, (0.5 + 0.0004 * k, 0.0, 0.0, 0.0)) for k in range(1, 500)]
    assert not any(fired)


def test_debounce_holds_a_change_back_then_fires_it():
    d = CommandEventDetector(threshold_norm=0.08, debounce_s=0.05)
    assert d.update(0.00, (0.5, 0.0, 0.0, 0.0))
    assert not d.update(0.02, (0.0, 0.0, 0.0, 0.0))  # inside the debounce
    assert not d.update(0.04, (0.0, 0.0, 0.0, 0.0))
    assert d.update(0.06, (0.0, 0.0, 0.0, 0.0))  # still standing: fires after it


def test_forced_events_bypass_debounce_and_threshold():
    d = CommandEventDetector(threshold_norm=0.08, debounce_s=0.05)
    d.update(0.00, (0.5, 0.0, 0.0, 0.0))
    assert d.update(0.01, (0.5, 0.0, 0.0, 0.0), forced=True)


def test_would_fire_changes_nothing():
    d = CommandEventDetector(threshold_norm=0.08, debounce_s=0.0)
    assert d.would_fire((0.5, 0.0, 0.0, 0.0))
    assert not d.would_fire((0.05, 0.0, 0.0, 0.0))
    assert d.reference == (0.0, 0.0, 0.0, 0.0)
    assert d.update(0.0, (0.5, 0.0, 0.0, 0.0))


def test_reset_returns_to_neutral_reference():
    d = CommandEventDetector(0.08, 0.05)
    d.update(0.0, (0.5, 0.0, 0.0, 0.0))
    d.reset()
    assert d.reference == (0.0, 0.0, 0.0, 0.0)
    assert d.update(0.001, (0.5, 0.0, 0.0, 0.0))  # debounce timer forgotten too


def test_sticks_active():
    assert not sticks_active((0.0, 0.0, 0.0, 0.0))
    assert sticks_active((0.0, 0.0, 0.01, 0.0))


# --- a hand ---------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_a_trembling_drifting_resting_hand_makes_almost_no_events(seed):
    # Tremor peaks (beats of 8-12 Hz) on top of drift reach the threshold about once in
    # 100 s; the first release's rule fired on tremor several times a second.
    t, x, _ = stick_signal([], 20.0, seed)
    assert len(events_of(t, x)) <= 1
    t, x, _ = stick_signal([(0.5, 0.6)], 20.0, seed)  # held deflected after one move
    ev = events_of(t, x)
    # The move's onset when the stick has moved by the threshold (the thumb's lag), no later.
    assert ev and 0.52 <= ev[0] <= 0.62
    assert len(ev) <= 2  # at most one more in 19.5 s of tremor and drift held


@pytest.mark.parametrize("seed", SEEDS)
def test_one_smooth_move_is_one_event_at_its_start(seed):
    t, x, _ = stick_signal([(1.0, 0.7), (3.0, -0.4)], 5.0, seed)
    ev = events_of(t, x)
    assert len(ev) == 2
    assert 1.0 <= ev[0] <= 1.1 and 3.0 <= ev[1] <= 3.1  # within 100 ms of the decision


def test_per_decision_events_and_stabilising_phases_over_seeds():
    """Across 10 seeds of a deciding pilot: about one event per decision, no tremor events,
    and every window opened by an event reaches its stabilising phase (the issue: 13 events/s
    and 86 % of windows preempted under the first release's rule)."""
    decisions = events = opened = reached = 0
    for seed in SEEDS:
        rng = np.random.default_rng(1000 + seed)
        plan = random_decisions(rng, 30.0)
        t, x, _ = stick_signal(plan, 30.0, seed)
        w = InteractionWindow(P.window, P.events)
        by_event, stabilised = [], set()
        for k in range(len(t)):
            s = w.update(float(t[k]), (0.0, 0.0, 0.0, float(x[k])))
            events += s.event
            if s.event:
                by_event.append(s.window_count)
            if s.phase is WindowPhase.STABILISING:
                stabilised.add(s.window_count)
        decisions += len(plan)
        opened += len(by_event)
        reached += sum(c in stabilised for c in by_event)
    print(f"\n{events} events for {decisions} decisions; {reached}/{opened} windows stabilised")
    assert 0.8 * decisions <= events <= 1.1 * decisions
    assert reached >= 0.9 * opened


def test_a_faster_shakier_hand_still_gets_its_stabilising_phases():
    hand = Hand(omega_rad_s=12.0, tremor_rms_norm=0.03, drift_rms_norm=0.03)
    opened = reached = 0
    for seed in SEEDS:
        rng = np.random.default_rng(2000 + seed)
        t, x, _ = stick_signal(random_decisions(rng, 20.0, 0.25, 1.0), 20.0, seed, hand)
        w = InteractionWindow(P.window, P.events)
        by_event, stabilised = [], set()
        for k in range(len(t)):
            s = w.update(float(t[k]), (float(x[k]), 0.0, 0.0, 0.0))
            if s.event:
                by_event.append(s.window_count)
            if s.phase is WindowPhase.STABILISING:
                stabilised.add(s.window_count)
        opened += len(by_event)
        reached += sum(c in stabilised for c in by_event)
    assert reached >= 0.9 * opened
