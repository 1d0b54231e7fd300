"""The `blimp` command line: a thin typer layer. Each command parses its options, checks them
(bad input is one `error:` line and exit code 2, before any process or session starts) and
calls one function of the module it runs. User-facing spellings (flight modes, vehicle ids)
come from the schemas. Commands that join a session (`pilot`, `telemetry`, `param`) find a
running `blimp sim` through its session file when given no endpoints (`services.session`).

Flags: `--flight-mode` is always the flight mode, `--zenoh-mode` always the Zenoh session mode;
the old `--mode` is refused with a hint.

This module is the table of commands; they live by concern in `service_commands` (one service
each), `sim_command` and `tool_commands`, on the shared pieces of `common` (options, the `error:`
guard, the checks, the service runner). Installed plugins add theirs after the table
(`services.plugins`, entry-point group `blimp.commands`): the lab's `experiment`, `bench`,
`sim-plots` and `dashboard screenshot`.
"""

from __future__ import annotations

import typer

from services.cli import keys_commands, service_commands, sim_command, tool_commands
from services.cli.common import plain_help
from services.plugins import register_commands

__all__ = ["app", "main"]

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="Human-assistive piloting of an indoor blimp: services, sim and tools.")
schemas_app = typer.Typer(no_args_is_help=True, help="Message schemas.")
param_app = typer.Typer(no_args_is_help=True, help="Read and change controller parameters live.")
app.add_typer(schemas_app, name="schemas")
app.add_typer(param_app, name="param")
app.add_typer(keys_commands.keys_app, name="keys")

# The commands in the order `blimp --help` lists them.
app.command()(service_commands.driver)
app.command()(service_commands.controller)
app.command()(service_commands.pilot)
app.command()(service_commands.telemetry)
app.command()(tool_commands.replay)
app.command()(tool_commands.export)
app.command()(service_commands.router)
app.command()(sim_command.sim)
app.command("mavlink")(service_commands.mavlink_bridge)
schemas_app.command("export")(tool_commands.schemas_export)
app.command()(tool_commands.topics)
app.command()(tool_commands.stop)
param_app.command("get")(tool_commands.param_get)
param_app.command("set")(tool_commands.param_set)
param_app.command("list")(tool_commands.param_list)
param_app.command("preset")(tool_commands.param_preset)

register_commands(app)  # after the table: a plugin cannot take a product command's name

plain_help(app)


def main() -> None:
    app()
