"""The keyboard pilot's terminal UI: sticks as bars, the vehicle's state, key help always shown.

Built with `rich` (already installed with typer; its `Live` display redraws a panel in place and
its recording console renders the same panel to text or SVG, which the tests and the README
picture, lab/keyboard_picture.py, use). `render` is pure: it takes what to show and returns a
renderable. The vehicle's mode, arming, failsafe and window phase come from its latest
`ControllerStatus`; the link state is how long ago that status arrived (`link_age_s`, on the
pilot's own clock).
"""

from __future__ import annotations

from typing import Any

from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from services.pilot.inputs import RawSticks

BAR_CELLS = 21
LINK_LOST_S = 0.5
"""Status older than this reads as a lost link (the controller publishes at the IMU rate)."""


def stick_bar(value_norm: float, cells: int = BAR_CELLS) -> Text:
    """`[-----|###------]`: the centre mark and a fill from it to the value, in [-1, 1]."""
    value = max(-1.0, min(1.0, value_norm))
    half = cells // 2
    filled = round(abs(value) * half)
    chars = ["─"] * cells
    chars[half] = "│"
    for i in range(1, filled + 1):
        chars[half + i if value > 0 else half - i] = "█"
    style = "bold green" if value > 0 else "bold red" if value < 0 else "dim"
    return Text("[", style="dim") + Text("".join(chars), style=style) + Text("]", style="dim")


def _state(status: Any, name: str) -> str:
    value = getattr(status, name, None)
    return str(getattr(value, "value", value)) if value is not None else "?"


def render(sticks: RawSticks, status: Any | None, link_age_s: float | None, key_help: str,
           *, title: str = "blimp keyboard pilot") -> Panel:
    """The panel: four stick bars, buttons, the vehicle's state and link, then the key help."""
    bars = Table.grid(padding=(0, 1))
    for name, value in (("surge", sticks.surge_norm), ("sway", sticks.sway_norm),
                        ("heave", sticks.heave_norm), ("yaw", sticks.yaw_norm)):
        bars.add_row(Text(f"{name:>5}"), stick_bar(value), Text(f"{value:+.2f}"))
    buttons = "ARM" if sticks.arm else "DISARM" if sticks.disarm else "-"
    request = sticks.mode_request.value if sticks.mode_request is not None else "-"
    state = Table.grid(padding=(0, 2))
    if link_age_s is None or status is None:
        link = Text("no vehicle status yet", style="bold yellow")
    elif link_age_s > LINK_LOST_S:
        link = Text(f"LINK LOST ({link_age_s:.1f} s)", style="bold red")
    else:
        link = Text(f"link ok ({link_age_s * 1000:.0f} ms)", style="green")
    armed = getattr(status, "armed", None)
    failsafe = _state(status, "failsafe")
    state.add_row("mode", Text(_state(status, "flight_mode"), style="bold"),
                  "armed", Text("ARMED" if armed else "disarmed" if armed is not None else "?",
                                style="bold red" if armed else ""))
    state.add_row("failsafe", Text(failsafe, style="" if failsafe in ("ok", "?") else "bold red"),
                  "window", Text(_state(status, "window_phase"), style="cyan"))
    state.add_row("link", link, "sent", Text(f"{buttons}  mode request {request}"))
    return Panel(Group(bars, Text(""), state, Text(""), Text(key_help, style="dim")),
                 title=title, border_style="blue")
