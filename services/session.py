"""Session files: how a running `blimp sim` is found by every other command, with no flags.

`blimp sim` writes one small JSON file per vehicle while it runs, `<runtime dir>/<vehicle>.json`,
holding the Zenoh endpoints its children listen on (loopback), its pid, its recording and web
viewer URL. Other commands call `find_session(vehicle_id)` (or `attach_endpoints`) and connect
to those endpoints when the user gave no `--connect`/`--listen`/`--zenoh-config`:
`blimp param get/set`, `blimp telemetry`, a second `blimp pilot`, the MAVLink bridge, the
benchmarks. A file whose pid is gone is stale and ignored (and removed when found).

The runtime dir is `$BLIMP_RUNTIME_DIR` if set (tests point it at a temporary folder), else
`$XDG_RUNTIME_DIR/blimp`, else `/tmp/blimp-<uid>`; it is created private to the user (0700).
The environment is read when a function is called, never at import.

API for other commands (stable; `mavlink` and `bench` use it)::

    from services.session import find_session, attach_endpoints
    info = find_session("blimp1")        # SessionInfo | None (only a live session)
    endpoints = attach_endpoints("blimp1")  # () when no session runs: fall back to defaults
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from schemas.common import VehicleId

SESSION_SUFFIX = ".json"


class SessionInfo(BaseModel):
    """What a running `blimp sim` publishes about itself."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    vehicle_id: VehicleId
    pid: int = Field(gt=0, description="The `blimp sim` process.")
    endpoints: tuple[str, ...] = Field(
        min_length=1, description="Zenoh endpoints to connect to (each child's listen endpoint).")
    started_unix_s: float = Field(description="Wall clock at start, s since the Unix epoch.")
    lockstep: bool = False
    recording: str | None = Field(None, description="The .rrd file being written, if any.")
    web_url: str | None = Field(None, description="The web viewer's URL, if served.")
    zenoh_configs: dict[str, str] = Field(
        default_factory=dict, description="A secured session (`blimp sim --secure`): role -> "
        "the Zenoh client config with that role's certificate, to attach with instead of "
        "`endpoints`.")
    keys_dir: str | None = Field(None, description="A signed session: its role keys' folder.")


def runtime_dir() -> Path:
    """Where session files live (see the module doc); not created here."""
    explicit = os.environ.get("BLIMP_RUNTIME_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_RUNTIME_DIR")
    if xdg and Path(xdg).is_dir():
        return Path(xdg) / "blimp"
    return Path(f"/tmp/blimp-{os.getuid()}")


def session_path(vehicle_id: str) -> Path:
    return runtime_dir() / f"{vehicle_id}{SESSION_SUFFIX}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive, but not ours to attach to
        return True
    return True


def _read(path: Path) -> SessionInfo | None:
    try:
        info = SessionInfo.model_validate_json(path.read_bytes())
    except (OSError, ValidationError, ValueError):
        return None
    if not _alive(info.pid):
        with contextlib.suppress(OSError):
            path.unlink()
        return None
    return info


def find_session(vehicle_id: str) -> SessionInfo | None:
    """The live `blimp sim` session of this vehicle, or None (no file, unreadable, or stale)."""
    return _read(session_path(vehicle_id))


def live_sessions() -> list[SessionInfo]:
    """Every live session on this machine, oldest first."""
    folder = runtime_dir()
    if not folder.is_dir():
        return []
    found = [_read(p) for p in sorted(folder.glob(f"*{SESSION_SUFFIX}"))]
    return sorted((s for s in found if s is not None), key=lambda s: s.started_unix_s)


def attach_endpoints(vehicle_id: str | None = None) -> tuple[str, ...]:
    """Endpoints to connect to: the vehicle's session (None: every live one); () if none."""
    sessions = [find_session(vehicle_id)] if vehicle_id is not None else live_sessions()
    out: list[str] = []
    for info in sessions:
        if info is not None:
            out += [e for e in info.endpoints if e not in out]
    return tuple(out)


class SessionBusyError(RuntimeError):
    """Another live session already runs for this vehicle id."""


def write_session(info: SessionInfo) -> Path:
    """Publish `info` (atomically); refuses if another live session holds the vehicle id."""
    path = session_path(info.vehicle_id)
    other = _read(path)
    if other is not None and other.pid != info.pid:
        raise SessionBusyError(
            f"a blimp sim for vehicle {info.vehicle_id!r} is already running (pid {other.pid}, "
            f"{path}); stop it or use another --vehicle-id")
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(info.model_dump_json(indent=2) + "\n")
    os.replace(tmp, path)
    return path


def update_session(vehicle_id: str, **changes: object) -> None:
    """Add what became known after start (the web URL, say) to our own session file."""
    info = find_session(vehicle_id)
    if info is None or info.pid != os.getpid():
        return
    write_session(info.model_copy(update=changes))


def remove_session(vehicle_id: str, pid: int | None = None) -> None:
    """Remove the vehicle's session file if it is ours (pid) or stale."""
    path = session_path(vehicle_id)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    owner = data.get("pid") if isinstance(data, dict) else None
    if owner == (pid or os.getpid()) or not isinstance(owner, int) or not _alive(owner):
        with contextlib.suppress(OSError):
            path.unlink()


def new_session(vehicle_id: str, endpoints: tuple[str, ...], *, lockstep: bool = False,
                recording: str | None = None, zenoh_configs: dict[str, str] | None = None,
                keys_dir: str | None = None) -> SessionInfo:
    return SessionInfo(vehicle_id=vehicle_id, pid=os.getpid(), endpoints=endpoints,
                       started_unix_s=time.time(), lockstep=lockstep, recording=recording,
                       zenoh_configs=zenoh_configs or {}, keys_dir=keys_dir)


def attach_credentials(vehicle_ids: tuple[str, ...], role: str) -> tuple[str, str | None] | None:
    """For a secured session of one of these vehicles (() = any): the Zenoh client config of
    `role` and the keys folder; None when none of them is secured."""
    sessions = [find_session(v) for v in vehicle_ids] if vehicle_ids else live_sessions()
    for info in sessions:
        if info is not None and role in info.zenoh_configs:
            return info.zenoh_configs[role], info.keys_dir
    return None
