"""The keyboard pilot's terminal UI, rendered with rich's recording console (its test harness)."""

from __future__ import annotations

import os
from types import SimpleNamespace

from rich.console import Console

from schemas.common import FailsafeState, Mode, WindowPhase
from services.pilot.inputs import Sticks
from services.pilot.keyboard import KEY_HELP
from services.pilot.tui import render, stick_bar


def _text(panel) -> str:
    """The panel as a person would read it on a 160-column terminal (one line per row)."""
    with open(os.devnull, "w") as sink:
        console = Console(record=True, width=160, file=sink)
        console.print(panel)
    return " ".join(console.export_text().split())


def _status(**kw):
    base = dict(flight_mode=Mode.ASSIST, armed=True, failsafe=FailsafeState.OK,
                window_phase=WindowPhase.BALANCING)
    return SimpleNamespace(**{**base, **kw})


def test_bars_fill_from_the_centre_towards_the_deflection():
    assert stick_bar(0.0).plain.count("█") == 0
    right, left = stick_bar(0.5).plain, stick_bar(-1.0).plain
    assert right.index("█") > right.index("│") and right.count("█") == 5
    assert left.rindex("█") < left.index("│") and left.count("█") == 10


def test_the_panel_shows_sticks_state_link_and_the_keys():
    text = _text(render(Sticks(surge_norm=0.5, yaw_norm=-0.25), _status(), 0.02, KEY_HELP))
    for fragment in ("surge", "+0.50", "-0.25", "assist", "ARMED", "balancing", "link ok",
                     "space centre all", "Ctrl-D quit"):
        assert fragment in text, fragment


def test_a_stale_status_reads_as_a_lost_link_and_failsafe_stands_out():
    text = _text(render(Sticks(), _status(failsafe=FailsafeState.PILOT_LOST,
                                             flight_mode=Mode.ASSIST, armed=True), 2.5, KEY_HELP))
    assert "LINK LOST: no vehicle status for 2.5 s" in text and "failsafe" in text
    # armed in failsafe, motors neutral: said as it was last seen
    assert "? (last pilot_lost)" in text and "? (last ARMED)" in text


def test_a_vehicle_gone_while_armed_is_not_shown_as_armed_now():
    text = _text(render(Sticks(), _status(), 3.0, KEY_HELP))
    assert "LINK LOST" in text and "link ok" not in text
    assert "? (last ARMED)" in text and "? (last assist)" in text
    assert text.count("ARMED") == 1, text  # only as the last value seen


def test_another_pilot_holding_the_vehicle_is_said():
    mine, theirs = "a" * 16, "b" * 16
    held = _text(render(Sticks(), _status(pilot_session=theirs), 0.02, KEY_HELP,
                        own_session=mine))
    assert f"ANOTHER PILOT HOLDS THE VEHICLE (session {theirs})" in held
    assert "your commands are ignored" in held
    for status in (_status(pilot_session=mine), _status(pilot_session=None)):
        text = _text(render(Sticks(), status, 0.02, KEY_HELP, own_session=mine))
        assert "ANOTHER PILOT" not in text


def test_before_any_status_it_says_so():
    assert "no vehicle status yet" in _text(render(Sticks(), None, None, KEY_HELP))
