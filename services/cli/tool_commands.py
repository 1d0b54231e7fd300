"""The ground tools: `replay`, `export`, `schemas export`, `topics`, `param get|set`."""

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
    grpc_port: Annotated[int, typer.Option(help="The web viewer's data port (gRPC).")] = 9876,
) -> None:
    """Open a recording in the Rerun viewer."""

    def main() -> int:
        from dashboards.recording import replay as do_replay

        return do_replay(rrd, web=web, web_port=web_port, grpc_port=grpc_port,
                         announce=typer.echo)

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


def schemas_export(out_dir: Annotated[Path, typer.Argument(help="Folder for the JSON Schema files.")]) -> None:
    """Write one JSON Schema per message (and the controller's parameters), so a client in any
    language can talk to the blimp."""

    def main() -> int:
        from schemas import MESSAGE_MODELS

        out_dir.mkdir(parents=True, exist_ok=True)
        from services.controller.params import ControllerParams

        # The runtime parameters too: each field's bounds, unit and changeable_while_armed.
        for model in (*MESSAGE_MODELS, ControllerParams):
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


def param_preset(
    name: Annotated[str, typer.Argument(help="A preset: paper (the defaults), held-repeat, pid-through.")],
    vehicle_id: VehicleOpt = "blimp1", connect: ConnectOpt = None,
) -> None:
    """Set a named preset of parameters (a departure from the paper has a name; the status
    reports the preset the values match as param_preset)."""

    def main() -> int:
        from services.controller.presets import preset_values

        check_vehicle_id(vehicle_id)
        try:
            values = preset_values(name)
        except ValueError as exc:
            raise CliError(str(exc)) from None
        return _param_query(vehicle_id, connect, {"op": "set", "source": "ground",
                                                 "values": values})

    guarded(main)


def param_list(
    vehicle_id: VehicleOpt = "blimp1", connect: ConnectOpt = None,
    offline: Annotated[bool, typer.Option("--offline", help="Print the defaults; ask no controller.")] = False,
) -> None:
    """Print every parameter: name, value, unit, bounds, may it change while armed, meaning.

    Values from the running controller (of the blimp sim session, or --connect); with no
    session, or with --offline, the defaults, and the first line says which."""

    def main() -> int:
        from services.param_client import ParamRefused, default_values, param_table, query_params
        from services.session import find_session

        check_vehicle_id(vehicle_id)
        if offline:
            origin, values = "# defaults (--offline: no controller asked)", default_values()
        elif not connect and find_session(vehicle_id) is None:
            origin = (f"# defaults: no running session of vehicle {vehicle_id!r} "
                      "(start `blimp sim`, or pass --connect to reach a controller)")
            values = default_values()
        else:
            settings = zenoh_settings("peer", connect, None, None, attach=(vehicle_id,))
            try:
                values = query_params(vehicle_id, settings, {"op": "get"})
            except ParamRefused as exc:
                raise CliError(str(exc)) from None
            origin = f"# values of the running controller of vehicle {vehicle_id!r}"
        typer.echo(origin)
        typer.echo("# armed = may change while the vehicle is armed (no: disarm first)")
        typer.echo(param_table(values))
        return 0

    guarded(main)


def stop(
    vehicle_id: VehicleOpt = "blimp1", connect: ConnectOpt = None,
    terminate: Annotated[bool, typer.Option(
        help="Flight termination: disarm and refuse every arm until the controller restarts.")
    ] = False,
    reason: Annotated[str, typer.Option(help="Why (logged by the controller, in its status).")
                      ] = "blimp stop from the command line",
    timeout_s: Annotated[float, typer.Option(help="Wait this long for the status to confirm.")
                         ] = 3.0,
) -> None:
    """Stop the vehicle now, whoever holds it: motors neutral and disarmed (a StopCommand).

    Repeats the stop until the controller's status shows the vehicle disarmed; exit code 1 if
    no status confirms it within --timeout-s."""

    def main() -> int:
        from schemas.stop import STOP_REASON_MAX_CHARS
        from services.stop_client import StopNotConfirmed, StopStation

        check_vehicle_id(vehicle_id)
        if not reason.isascii() or not reason.isprintable() or not (
                1 <= len(reason) <= STOP_REASON_MAX_CHARS):
            raise CliError(f"--reason: 1-{STOP_REASON_MAX_CHARS} printable ASCII characters")
        if not 0 < timeout_s <= 60:
            raise CliError("--timeout-s: more than 0, at most 60")
        settings = zenoh_settings("peer", connect, None, None, attach=(vehicle_id,))
        action = "terminate" if terminate else "disarm"
        with StopStation(vehicle_id, settings) as station:
            try:
                status = station.stop(action, reason, timeout_s)
            except StopNotConfirmed as exc:
                typer.echo(f"error: {exc}", err=True)
                return 1
        typer.echo(f"{vehicle_id}: {status.arming.value}; controller says: {status.stop}")
        return 0

    guarded(main)
