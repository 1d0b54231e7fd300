"""`blimp keys`: the deployment's role keys for signed commands (`services.common.keys`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from services.cli.common import CliError, guarded

keys_app = typer.Typer(no_args_is_help=True,
                       help="Role keys that sign commands (pilot, motors, IMU, parameters).")


@keys_app.command("init")
def keys_init(
    folder: Annotated[Path, typer.Argument(help="Folder for the key files (made 0700).")],
    role: Annotated[list[str] | None, typer.Option("--role", help="Only this role (repeatable): ground, controller, driver, telemetry.")] = None,
) -> None:
    """Make one secret key per role (32 random bytes, mode 0600); existing keys are kept."""

    def main() -> int:
        from schemas.signing import ROLES
        from services.common.keys import init_keys

        roles = tuple(role or ROLES)
        unknown = [r for r in roles if r not in ROLES]
        if unknown:
            raise CliError(f"--role {unknown[0]!r}: use {', '.join(ROLES)}")
        made = init_keys(folder, roles)
        kept = [r for r in roles if folder / f"{r}.key" not in made]
        typer.echo(f"keys in {folder}: made {', '.join(p.stem for p in made) or 'none'}"
                   + (f"; kept {', '.join(kept)}" if kept else "")
                   + " (never commit them; copy each machine only the keys it needs)")
        return 0

    guarded(main)


@keys_app.command("show")
def keys_show(
    folder: Annotated[Path, typer.Argument(help="A keys folder.")],
) -> None:
    """Each key's role and fingerprint (not the secret): the two machines must agree."""

    def main() -> int:
        from services.common.keys import load_keys

        keys = load_keys(folder)
        if not keys:
            raise CliError(f"no key files in {folder}")
        for role, key in keys.items():
            typer.echo(f"{role:<10} {key.fingerprint.hex()}")
        return 0

    guarded(main)
