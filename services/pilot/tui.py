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

from services.pilot.inputs import Sticks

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


def render(sticks: Sticks, status: Any | None, link_age_s: float | None, key_help: str,
           *, title: str = "blimp keyboard pilot", own_session: str | None = None) -> Panel:
    """The panel: four stick bars, buttons, the vehicle's state and link, then the key help.

    With the link lost the vehicle's state is not shown as if current: each value reads `?`
    with the last one seen. `own_session` (this pilot's Header.session) against the status's
    `pilot_session` says whether the vehicle follows this pilot or another one holds it (whose
    commands it obeys while this pilot's are ignored)."""
    bars = Table.grid(padding=(0, 1))
    for name, value in (("surge", sticks.surge_norm), ("sway", sticks.sway_norm),
                        ("heave", sticks.heave_norm), ("yaw", sticks.yaw_norm)):
        bars.add_row(Text(f"{name:>5}"), stick_bar(value), Text(f"{value:+.2f}"))
    buttons = "ARM" if sticks.arm else "DISARM" if sticks.disarm else "-"
    request = sticks.mode_request.value if sticks.mode_request is not None else "-"
    state = Table.grid(padding=(0, 2))
    lost = link_age_s is not None and status is not None and link_age_s > LINK_LOST_S
    if link_age_s is None or status is None:
        link = Text("no vehicle status yet", style="bold yellow")
    elif lost:
        link = Text(f"LINK LOST: no vehicle status for {link_age_s:.1f} s", style="bold red")
    else:
        link = Text(f"link ok ({link_age_s * 1000:.0f} ms)", style="green")
    armed = getattr(status, "armed", None)
    armed_text = "ARMED" if armed else "disarmed" if armed is not None else "?"
    failsafe = _state(status, "failsafe")

    def shown(text: str, style: str) -> Text:
        # A lost vehicle's last state is history, not the present: say so.
        return Text(f"? (last {text})", style="dim") if lost else Text(text, style=style)

    state.add_row("mode", shown(_state(status, "flight_mode"), "bold"),
                  "armed", shown(armed_text, "bold red" if armed else ""))
    state.add_row("failsafe",
                  shown(failsafe, "" if failsafe in ("ok", "?") else "bold red"),
                  "window", shown(_state(status, "window_phase"), "cyan"))
    state.add_row("link", link, "sent", Text(f"{buttons}  mode request {request}"))
    rows = [bars, Text(""), state]
    holder = getattr(status, "pilot_session", None)
    if holder is not None and own_session is not None and holder != own_session and not lost:
        rows += [Text(""), Text(f"ANOTHER PILOT HOLDS THE VEHICLE (session {holder}): your "
                                "commands are ignored until it disarms", style="bold red")]
    return Panel(Group(*rows, Text(""), Text(key_help, style="dim")),
                 title=title, border_style="blue")
