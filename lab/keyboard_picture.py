"""The README's picture of the keyboard pilot's terminal UI (`make pilot-screenshot`):
`python -m lab.keyboard_picture --svg F.svg [--png F.png]` renders a representative panel with
`rich` and, for the PNG, headless Chromium."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.panel import Panel

from services.pilot.inputs import Sticks
from services.pilot.keyboard import KEY_HELP
from services.pilot.tui import render


def demo_panel() -> Panel:
    """A representative panel (for the README picture)."""
    from types import SimpleNamespace

    status = SimpleNamespace(flight_mode=SimpleNamespace(value="assist"), armed=True,
                             failsafe=SimpleNamespace(value="ok"),
                             window_phase=SimpleNamespace(value="balancing"))
    return render(Sticks(surge_norm=0.5, yaw_norm=-0.25), status, 0.012, KEY_HELP)


def main() -> None:
    parser = argparse.ArgumentParser(description="Render the keyboard pilot's UI to SVG/PNG.")
    parser.add_argument("--svg", type=Path, required=True)
    parser.add_argument("--png", type=Path, help="Also a PNG (via headless Chromium).")
    args = parser.parse_args()
    with open("/dev/null", "w") as sink:
        console = Console(record=True, width=100, file=sink)
        console.print(demo_panel())
    args.svg.parent.mkdir(parents=True, exist_ok=True)
    console.save_svg(str(args.svg), title="blimp pilot --input keyboard")
    if args.png:
        from playwright.sync_api import sync_playwright

        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=[
                "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync"])
            page = browser.new_page(viewport={"width": 1000, "height": 420})
            page.goto(args.svg.resolve().as_uri())
            page.screenshot(path=str(args.png))
            browser.close()
    print(args.svg)


if __name__ == "__main__":
    main()
