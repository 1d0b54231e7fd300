"""The product's extension points: what a distribution installed beside it may add.

The product (schemas, services, dashboards) runs on its own and never imports a plugin by
name; an installed distribution adds to it through two entry-point groups (the lab's are
declared in lab/pyproject.toml):

- `blimp.commands`: a function `register(app: typer.Typer) -> None` adding commands or command
  groups to `blimp` (the lab's `experiment`, `bench`, `sim-plots`, `dashboard screenshot`).
  A name the product already has is refused: a plugin cannot replace a product command.
- `blimp.pilot_inputs`: one entry per `--input NAME[:ARG]` kind beyond the product's own
  (script, keyboard, joystick), named by the kind, loading a `PilotInputKind`. A kind's own
  settings are its table of the pilot's config, named by the kind (`[synthetic]`, `--set
  synthetic.seed=7`), not keys of the product's `PilotConfig`.

A plugin that fails to load is one `warning:` line on stderr and is skipped; the product's own
commands and inputs keep working.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import cache
from importlib.metadata import EntryPoint, entry_points
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import typer

    from services.pilot.inputs import PilotSource

COMMANDS_GROUP = "blimp.commands"
PILOT_INPUTS_GROUP = "blimp.pilot_inputs"
PRODUCT_INPUTS = ("script", "keyboard", "joystick")


@runtime_checkable
class PilotInputKind(Protocol):
    """A pilot input kind a plugin adds: `blimp pilot --input NAME[:ARG]`, `blimp sim --pilot`.

    Optionally `settings`, a pydantic model class: the kind's own settings, the `[NAME]` table
    of the pilot's config (`--set NAME.KEY=VALUE`), validated with the rest of the config; the
    source reads them as `config.input_settings(NAME)`. A kind without it takes no table.
    """

    usage: str
    """How a user spells it, for the error that lists the kinds (e.g. `synthetic[:N]`)."""
    flies_to_ring: bool
    """Its task is the pilot's target ring (`PilotConfig.ring`): `blimp sim` has telemetry draw
    it."""

    def check(self, arg: str) -> None:
        """Raise `ConfigError` (one line) for a bad ARG, before any process starts."""

    def make_source(self, arg: str, config: Any) -> PilotSource:
        """The source for ARG with the pilot service's `PilotConfig` (its own settings in
        `config.input_settings(NAME)`)."""


def _warn(entry: EntryPoint, exc: BaseException) -> None:
    print(f"warning: plugin {entry.name} ({entry.value}) not loaded: "
          f"{type(exc).__name__}: {exc}", file=sys.stderr)


def _load(group: str) -> dict[str, Any]:
    loaded: dict[str, Any] = {}
    for entry in sorted(entry_points(group=group), key=lambda e: e.name):
        try:
            loaded[entry.name] = entry.load()
        except Exception as exc:  # a broken plugin must not take the product's commands down
            _warn(entry, exc)
    return loaded


@cache
def pilot_inputs() -> dict[str, PilotInputKind]:
    """The installed plugins' pilot input kinds by name (the product's own never among them)."""
    kinds: dict[str, PilotInputKind] = {}
    for name, kind in _load(PILOT_INPUTS_GROUP).items():
        if name in PRODUCT_INPUTS or not isinstance(kind, PilotInputKind):
            print(f"warning: plugin pilot input {name!r} refused: a product kind's name or not "
                  "a PilotInputKind", file=sys.stderr)
            continue
        kinds[name] = kind
    return kinds


def input_usage() -> str:
    """Every `--input` kind as a user spells it, for error messages."""
    usages = ["script:FILE", "keyboard", "joystick[:DEVICE]",
              *(kind.usage for kind in pilot_inputs().values())]
    return ", ".join(usages[:-1]) + " or " + usages[-1]


def _command_name(info: Any) -> str:
    if info.name:
        return str(info.name)
    callback: Callable[..., Any] = info.callback
    return callback.__name__.lower().replace("_", "-")


def register_commands(app: typer.Typer) -> list[str]:
    """Add every installed plugin's commands to `app`; returns the names added."""
    import typer

    taken = {_command_name(c) for c in app.registered_commands}
    taken |= {g.name or "" for g in app.registered_groups}
    added: list[str] = []
    for name, register in _load(COMMANDS_GROUP).items():
        staging = typer.Typer()
        try:
            register(staging)
        except Exception as exc:
            print(f"warning: plugin {name} commands not registered: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            continue
        entries = [(_command_name(c), c, app.registered_commands)
                   for c in staging.registered_commands]
        entries += [(g.name or "", g, app.registered_groups) for g in staging.registered_groups]
        for command, info, into in entries:
            if command in taken:
                print(f"warning: plugin {name}: command {command!r} refused (the product has it)",
                      file=sys.stderr)
                continue
            into.append(info)
            taken.add(command)
            added.append(command)
    return added
