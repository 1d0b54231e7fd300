"""The Rerun viewer binary of this environment and the environment a viewer child runs in.

Shared by `blimp replay` and `blimp telemetry` (dashboards/recording.py) and the lab's headless
screenshots, which start the viewer as a child process they can stop.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path


class RendererUnavailable(RuntimeError):
    """No graphics stack the headless viewer can render with; the message says what to install."""


def rerun_executable() -> Path:
    """The Rerun viewer binary of this environment (not the Python wrapper, so it can be killed)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        binary = Path(spec.origin).parent / "rerun"
        if binary.exists():
            return binary
    beside = Path(sys.executable).parent / "rerun"
    if beside.exists():
        return beside
    found = shutil.which("rerun")
    if found:
        return Path(found)
    raise RendererUnavailable("the rerun executable was not found (pip install rerun-sdk)")


def viewer_env() -> dict[str, str]:
    """Environment of a viewer child: no log toasts in the picture, a runtime dir for winit.

    Analytics are a per-user setting in Rerun 0.41 (`rerun analytics disable`); it reads no
    environment variable to turn them off.
    """
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "error")
    env.setdefault("XDG_RUNTIME_DIR", tempfile.gettempdir())
    return env
