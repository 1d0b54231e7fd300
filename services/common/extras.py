"""Which optional install ("extra") a missing module belongs to, for a one-line CLI error.

`pip install blimp-assist[vehicle]` (the SBC) has no Rerun, pygame, matplotlib or DataFusion;
`[ground]` has no I2C library. A command that needs a module of the other extra fails with
`error: blimp telemetry needs the 'ground' extra (rerun is not installed): pip install
'blimp-assist[ground]'` instead of a traceback. Pure: no zenoh, no rerun.
"""

from __future__ import annotations

# Top-level module name -> (extra, distribution) as pyproject.toml declares them.
EXTRA_OF_MODULE: dict[str, tuple[str, str]] = {
    "rerun": ("ground", "rerun-sdk"),
    "pygame": ("ground", "pygame-ce"),
    "matplotlib": ("ground", "matplotlib"),
    "datafusion": ("ground", "datafusion"),
    "pyarrow": ("ground", "pyarrow (with rerun-sdk)"),
    "pymavlink": ("ground", "pymavlink"),
    "smbus2": ("vehicle", "smbus2"),
}


class MissingExtraError(RuntimeError):
    """A module of an optional extra is not installed; the message is one line."""


def missing_extra_message(exc: ModuleNotFoundError, command: str | None = None) -> str | None:
    """The one-line reason for `exc` if its module belongs to an extra, else None."""
    name = (exc.name or "").split(".")[0]
    if name not in EXTRA_OF_MODULE:
        return None
    extra, dist = EXTRA_OF_MODULE[name]
    who = f"blimp {command}" if command else "this command"
    return (f"{who} needs the '{extra}' extra ({dist} is not installed): "
            f"pip install 'blimp-assist[{extra}]'")


def require(module: str, command: str | None = None) -> None:
    """Import-check `module` now; raise MissingExtraError (one line) if its extra is missing."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        message = missing_extra_message(ModuleNotFoundError(name=module), command)
        raise MissingExtraError(message or f"{module} is not installed")
