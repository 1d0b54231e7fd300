"""The ground tools: `replay`, `export`, `dashboard screenshot`, `schemas export`, `topics`,
`param get|set`, `bench` and `sim-plots`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from services.cli.common import (
    CliError,
    ConnectOpt,
    VehicleOpt,
    check_vehicle_id,
    guarded,
    zenoh_settings,
)


def replay(
    rrd: Annotated[Path, typer.Argument(help="A .rrd recording.")],
    web: Annotated[bool | None, typer.Option("--web/--native", help="Default: web when there is no display.")] = None,
    web_port: Annotated[int, typer.Option(help="Web viewer port.")] = 9090,
) -> None:
    """Open a recording in the Rerun viewer."""

    def main() -> int:
        from dashboards.recording import replay as do_replay

        return do_replay(rrd, web=web, web_port=web_port, announce=typer.echo)

    guarded(main)


def export(
    rrd: Annotated[Path, typer.Argument(help="A .rrd recording.")],
    fmt: Annotated[str, typer.Option("--format", help="csv or parquet.")] = "csv",
    out: Annotated[Path | None, typer.Option(help="Output folder (default: next to the file).")] = None,
) -> None:
    """Write a recorded flight as tables (one per entity group), read with Rerun's own reader."""

    def main() -> int:
        from dashboards.export import export_rrd

        if fmt not in ("csv", "parquet"):
            raise CliError(f"--format {fmt!r}: use csv or parquet")
        if not rrd.is_file():
            raise CliError(f"{rrd}: no such recording")
        for path in export_rrd(rrd, out or rrd.with_suffix(""), fmt):
            typer.echo(str(path))
        return 0

    guarded(main)


def dashboard_screenshot(
    rrd: Annotated[Path, typer.Argument(help="A .rrd recording.")],
    out_png: Annotated[Path, typer.Argument(help="PNG to write.")],
    width: int = 1280, height: int = 720,
) -> None:
    """Render the dashboard of a recording to a PNG with the headless native viewer."""

    def main() -> int:
        from dashboards.screenshot import screenshot

        if not rrd.is_file():
            raise CliError(f"{rrd}: no such recording")
        screenshot(rrd, out_png, size=(width, height))
        typer.echo(str(out_png))
        return 0

    guarded(main)


def schemas_export(out_dir: Annotated[Path, typer.Argument(help="Folder for the JSON Schema files.")]) -> None:
    """Write one JSON Schema per message, so a client in any language can talk to the blimp."""

    def main() -> int:
        from schemas import MESSAGE_MODELS

        out_dir.mkdir(parents=True, exist_ok=True)
        for model in MESSAGE_MODELS:
            path = out_dir / f"{model.__name__}.schema.json"
            path.write_text(json.dumps(model.model_json_schema(), indent=2) + "\n")
            typer.echo(str(path))
        return 0

    guarded(main)


def topics() -> None:
    """Print the key-expression table."""
    from schemas.topics import markdown_table

    typer.echo(markdown_table())


def _param_query(vehicle_id: str, connect: list[str] | None, body: dict[str, Any]) -> int:
    from services.param_client import ParamRefused, query_params

    settings = zenoh_settings("peer", connect, None, None, attach=(vehicle_id,))
    try:
        values = query_params(vehicle_id, settings, body)
    except ParamRefused as exc:
        raise CliError(str(exc)) from None
    typer.echo(json.dumps(values, indent=2, sort_keys=True))
    return 0


def param_get(vehicle_id: VehicleOpt = "blimp1", connect: ConnectOpt = None) -> None:
    """Print the controller's parameters (of the running blimp sim, unless --connect)."""
    def main() -> int:
        check_vehicle_id(vehicle_id)
        return _param_query(vehicle_id, connect, {"op": "get"})

    guarded(main)


def param_set(
    assignments: Annotated[list[str], typer.Argument(help="NAME=VALUE pairs.")],
    vehicle_id: VehicleOpt = "blimp1", connect: ConnectOpt = None,
) -> None:
    """Change controller parameters; invalid values are refused with a reason."""

    def main() -> int:
        from services.common.config import parse_set

        check_vehicle_id(vehicle_id)
        return _param_query(vehicle_id, connect, {"op": "set", "source": "ground",
                                                 "values": parse_set(assignments)})

    guarded(main)


def bench(
    group: Annotated[str, typer.Argument(
        help="latency, loop, sim, telemetry, soak, rt or all.")] = "all",
    quick: Annotated[bool, typer.Option(help="Short runs (keeps the command working).")] = False,
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="Write the report (schema: docs/bench/bench.schema.json).")] = None,
    minutes: Annotated[float | None, typer.Option(
        help="Soak length, min (default 10; 0.1 with --quick).")] = None,
    hogs: Annotated[int, typer.Option(help="rt: busy processes beside the services.")] = 2,
    seconds: Annotated[float | None, typer.Option(
        help="rt: measured seconds per condition and rate (default 30; 2 with --quick).")] = None,
) -> None:
    """Measure every speed figure with its target: a table, and JSON with the machine and load."""

    def main() -> int:
        from services.bench import BenchArgumentError
        from services.bench import main as bench_main

        try:
            return bench_main(group, quick, json_file, minutes, echo=typer.echo, hogs=hogs,
                              seconds=seconds)
        except BenchArgumentError as exc:
            raise CliError(str(exc)) from exc

    guarded(main)


def sim_plots(out_dir: Annotated[Path, typer.Argument(help="Folder for the PNGs.")] = Path("docs/img")) -> None:
    """Plot a free swing and a forward-thrust step (pitch versus time) of the sim."""

    def main() -> int:
        from services.driver.physics.plots import make_physics_plots

        for path in make_physics_plots(out_dir):
            typer.echo(str(path))
        return 0

    guarded(main)
