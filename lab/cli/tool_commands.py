"""The lab's tools: `blimp dashboard screenshot`, `blimp bench` and `blimp sim-plots`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from services.cli.common import CliError, guarded


def dashboard_screenshot(
    rrd: Annotated[Path, typer.Argument(help="A .rrd recording.")],
    out_png: Annotated[Path, typer.Argument(help="PNG to write.")],
    width: int = 1280, height: int = 720,
) -> None:
    """Render the dashboard of a recording to a PNG with the headless native viewer."""

    def main() -> int:
        from lab.screenshot import RendererUnavailable, ScreenshotError, screenshot

        if not rrd.is_file():
            raise CliError(f"{rrd}: no such recording")
        try:
            screenshot(rrd, out_png, size=(width, height))
        except (RendererUnavailable, ScreenshotError) as exc:
            raise CliError(str(exc)) from exc
        typer.echo(str(out_png))
        return 0

    guarded(main)


def bench(
    group: Annotated[str, typer.Argument(
        help="latency, loop, sim, telemetry, mavlink, soak or all.")] = "all",
    quick: Annotated[bool, typer.Option(help="Short runs (keeps the command working).")] = False,
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="Write the report (schema: docs/bench/bench.schema.json).")] = None,
    minutes: Annotated[float | None, typer.Option(
        help="Soak length, min (default 10; 0.1 with --quick).")] = None,
) -> None:
    """Measure every speed figure with its target: a table, and JSON with the machine and load."""

    def main() -> int:
        from lab.bench import BenchArgumentError
        from lab.bench import main as bench_main

        try:
            return bench_main(group, quick, json_file, minutes, echo=typer.echo)
        except BenchArgumentError as exc:
            raise CliError(str(exc)) from exc

    guarded(main)


def sim_plots(out_dir: Annotated[Path, typer.Argument(help="Folder for the PNGs.")] = Path("docs/img")) -> None:
    """Plot a free swing and a forward-thrust step (pitch versus time) of the sim."""

    def main() -> int:
        from lab.physics.plots import make_physics_plots

        for path in make_physics_plots(out_dir):
            typer.echo(str(path))
        return 0

    guarded(main)
