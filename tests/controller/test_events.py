"""Command event detection: threshold against the opening command, debounce, forced events."""

from __future__ import annotations

from services.controller.events import CommandEventDetector, sticks_active


def test_small_changes_are_not_events_large_ones_are():
    d = CommandEventDetector(threshold_norm=0.05, debounce_s=0.0)
    assert not d.update(0.0, (0.04, 0.0, 0.0, 0.0))
    assert d.update(0.01, (0.06, 0.0, 0.0, 0.0))
    assert d.reference == (0.06, 0.0, 0.0, 0.0)


def test_slow_drift_is_measured_from_the_opening_command():
    # Each step moves 0.02, below the threshold; the event fires once the total exceeds it.
    d = CommandEventDetector(threshold_norm=0.05, debounce_s=0.0)
    fired = [d.update(k * 0.01, (0.02 * k, 0.0, 0.0, 0.0)) for k in range(1, 8)]
    assert fired == [False, False, True, False, False, True, False]


def test_every_axis_counts():
    for axis in range(4):
        d = CommandEventDetector(0.05, 0.0)
        s = [0.0] * 4
        s[axis] = -0.5
        assert d.update(0.0, tuple(s))  # type: ignore[arg-type]


def test_debounce_holds_a_change_back_then_fires_it():
    d = CommandEventDetector(threshold_norm=0.05, debounce_s=0.05)
    assert d.update(0.00, (0.5, 0.0, 0.0, 0.0))
    assert not d.update(0.02, (0.0, 0.0, 0.0, 0.0))  # inside the debounce
    assert not d.update(0.04, (0.0, 0.0, 0.0, 0.0))
    assert d.update(0.05, (0.0, 0.0, 0.0, 0.0))  # still standing: fires at the end
    assert d.reference == (0.0, 0.0, 0.0, 0.0)


def test_a_change_reverted_inside_the_debounce_is_no_event():
    d = CommandEventDetector(threshold_norm=0.05, debounce_s=0.05)
    d.update(0.00, (0.5, 0.0, 0.0, 0.0))
    assert not d.update(0.02, (0.0, 0.0, 0.0, 0.0))
    assert not d.update(0.06, (0.5, 0.0, 0.0, 0.0))


def test_forced_events_bypass_debounce_and_threshold():
    d = CommandEventDetector(threshold_norm=0.05, debounce_s=0.05)
    d.update(0.00, (0.5, 0.0, 0.0, 0.0))
    assert d.update(0.01, (0.5, 0.0, 0.0, 0.0), forced=True)


def test_reset_returns_to_neutral_reference():
    d = CommandEventDetector(0.05, 0.05)
    d.update(0.0, (0.5, 0.0, 0.0, 0.0))
    d.reset()
    assert d.reference == (0.0, 0.0, 0.0, 0.0)
    assert d.update(0.001, (0.5, 0.0, 0.0, 0.0))  # debounce timer forgotten too


def test_sticks_active():
    assert not sticks_active((0.0, 0.0, 0.0, 0.0))
    assert sticks_active((0.0, 0.0, 0.01, 0.0))
