"""The lab's commands of the `blimp` command line, added through the product's plugin point
(`services.plugins`, entry point `blimp.commands` in lab/pyproject.toml): `blimp experiment
crossing|tradeoff`, `blimp bench`, `blimp sim-plots`, `blimp dashboard screenshot`."""

from __future__ import annotations

import typer

from lab.cli import experiment_commands, tool_commands


def register(app: typer.Typer) -> None:
    """Add the lab's commands to `app` (the product refuses a name it already has)."""
    dashboard_app = typer.Typer(no_args_is_help=True, help="Dashboard tools.")
    experiment_app = typer.Typer(no_args_is_help=True, help="Experiments of the paper.")
    app.add_typer(dashboard_app, name="dashboard")
    app.add_typer(experiment_app, name="experiment")
    dashboard_app.command("screenshot")(tool_commands.dashboard_screenshot)
    experiment_app.command("crossing")(experiment_commands.experiment_crossing)
    experiment_app.command("tradeoff")(experiment_commands.experiment_tradeoff)
    app.command()(tool_commands.bench)
    app.command("sim-plots")(tool_commands.sim_plots)
