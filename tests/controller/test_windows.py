"""The preemptive window scheduler, stepped at 100 Hz with explicit sample times."""

from __future__ import annotations

import pytest

from schemas.common import WindowPhase
from services.controller.windows import WindowScheduler

DT = 0.01
B, S, ID = WindowPhase.BALANCING, WindowPhase.STABILISING, WindowPhase.IDLE


def run(events: set[int], active: list[bool] | bool, n: int, t0: float = 0.0):
    ws = WindowScheduler(0.2, 0.1)
    out = []
    for k in range(n):
        act = active[k] if isinstance(active, list) else active
        out.append(ws.update(t0 + k * DT, k in events, act))
    return out


def phases(states):
    return [s.phase for s in states]


@pytest.mark.parametrize("t0", [0.0, 12345.67])
def test_one_event_neutral_sticks_balance_stabilise_idle(t0):
    # Given sticks at neutral and one event at sample 5, when stepping at 100 Hz,
    # then samples 5..14 balance (100 ms), 15..24 stabilise (100 ms), and 25.. are idle.
    st = run({5}, False, 40, t0)
    assert phases(st[:5]) == [ID] * 5
    assert phases(st[5:15]) == [B] * 10
    assert phases(st[15:25]) == [S] * 10
    assert phases(st[25:]) == [ID] * 15
    assert st[5].opened_at_s == pytest.approx(t0 + 0.05)
    assert st[5].opened_now and not st[6].opened_now
    assert st[14].time_in_window_s == pytest.approx(0.09)
    assert st[30].time_in_window_s == 0.0
    assert st[-1].window_count == 1


def test_held_stick_repeats_windows_back_to_back_on_the_grid():
    st = run({0}, True, 100)
    assert phases(st) == ([B] * 10 + [S] * 10) * 5
    opened = [s.opened_at_s for s in st if s.opened_now]
    assert opened == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8])
    assert st[-1].window_count == 5


def test_preemption_restarts_at_the_events_sample():
    # A new event during the stabilising phase of the first window abandons it at once.
    st = run({0, 17}, False, 60)
    assert phases(st[:17]) == [B] * 10 + [S] * 7
    assert st[17].phase is B and st[17].opened_at_s == pytest.approx(0.17)
    assert phases(st[17:37]) == [B] * 10 + [S] * 10
    assert phases(st[37:]) == [ID] * 23
    assert st[-1].window_count == 2


def test_preemption_during_balancing():
    st = run({0, 4}, True, 30)
    assert st[4].opened_at_s == pytest.approx(0.04) and st[4].phase is B
    assert phases(st[4:24]) == [B] * 10 + [S] * 10
    assert st[24].opened_at_s == pytest.approx(0.24)


def test_release_to_neutral_goes_idle_after_the_last_window():
    active = [True] * 30 + [False] * 30
    st = run({0}, active, 60)
    # Windows at 0.0 and 0.2 complete; the one opened at 0.2 ends at 0.4 -> idle from sample 40.
    assert phases(st[:40]) == ([B] * 10 + [S] * 10) * 2
    assert phases(st[40:]) == [ID] * 20


def test_held_but_sub_threshold_stick_found_idle_opens_a_window():
    st = run(set(), True, 25)
    assert st[0].phase is B and st[0].opened_now
    assert phases(st[:20]) == [B] * 10 + [S] * 10


def test_a_gap_in_samples_skips_whole_windows():
    ws = WindowScheduler(0.2, 0.1)
    ws.update(0.0, True, True)
    s = ws.update(0.53, False, True)  # 2 windows missed: the grid is kept
    assert s.opened_at_s == pytest.approx(0.4) and s.phase is S


def test_repeated_and_past_samples_do_not_rewind():
    ws = WindowScheduler(0.2, 0.1)
    ws.update(1.0, True, False)
    a = ws.update(1.12, False, False)
    b = ws.update(1.12, False, False)
    c = ws.update(1.05, False, False)
    assert a.phase is b.phase is c.phase is S
    assert c.time_in_window_s == pytest.approx(0.12)


def test_reset_abandons_the_window_but_keeps_the_count():
    ws = WindowScheduler(0.2, 0.1)
    ws.update(0.0, True, True)
    ws.reset()
    s = ws.update(0.01, False, False)
    assert s.phase is ID and s.window_count == 1


def test_timing_change_applies_to_the_running_window():
    ws = WindowScheduler(0.2, 0.1)
    ws.update(0.0, True, False)
    ws.set_timing(0.4, 0.3)
    assert ws.update(0.25, False, False).phase is B
    assert ws.update(0.35, False, False).phase is S
    with pytest.raises(ValueError):
        ws.set_timing(0.2, 0.3)


# --- InteractionWindow: hand-back readings, the release tail, the per-phase policy -------------

from services.controller.interaction import InteractionWindow  # noqa: E402
from services.controller.params import ControllerParams, apply_param_update  # noqa: E402


def _phases(w: InteractionWindow, sticks_at, t0: float, n: int) -> list[WindowPhase]:
    return [w.update(t0 + 0.01 * k, sticks_at(t0 + 0.01 * k)).phase for k in range(n)]


def test_repeat_runs_windows_back_to_back_while_a_stick_is_held():
    p = apply_param_update(ControllerParams(), {"window.hand_back": "repeat"})
    w = InteractionWindow(p.window, p.events)
    phases = _phases(w, lambda t: (0.5, 0.0, 0.0, 0.0), 0.0, 100)
    assert WindowPhase.IDLE not in phases


def test_literal_hands_back_after_each_window_even_while_held():
    p = ControllerParams()  # the default: the paper's reading
    w = InteractionWindow(p.window, p.events)
    phases = _phases(w, lambda t: (0.5, 0.0, 0.0, 0.0), 0.0, 100)
    assert phases[:20] == [B] * 10 + [S] * 10 and set(phases[20:]) == {ID}
    # The next event (a new movement) opens the next window.
    assert w.update(1.0, (0.9, 0.0, 0.0, 0.0)).phase is B


def test_tail_continues_after_centring_and_fades():
    p = ControllerParams()
    w = InteractionWindow(p.window, p.events, tail_s=1.0, tail_fade_s=0.5)
    _phases(w, lambda t: (0.5, 0.0, 0.0, 0.0), 0.0, 50)
    states = [w.update(0.5 + 0.01 * k, (0.0, 0.0, 0.0, 0.0)) for k in range(160)]
    assert states[0].event and states[0].in_tail
    assert all(s.phase is not ID for s in states[:100])
    assert [s.fade for s in states[:50]] == [1.0] * 50
    assert states[75].fade == pytest.approx(0.5, abs=0.03) and states[99].fade < 0.03
    assert all(s.phase is ID and s.fade == 0.0 for s in states[125:])


def test_phase_policy_pid_and_stabiliser_flags():
    p = apply_param_update(
        ControllerParams(),
        {"window.pid_in_stabilising_phase": False, "window.stabiliser_release_before_end_s": 0.05},
    )
    w = InteractionWindow(p.window, p.events)
    states = [w.update(0.01 * k, (0.5, 0.0, 0.0, 0.0)) for k in range(20)]
    assert all(s.balancing_active and not s.stabilising_active for s in states[:10])
    assert all(not s.balancing_active for s in states[10:])
    assert [s.stabilising_active for s in states[10:]] == [True] * 5 + [False] * 5
