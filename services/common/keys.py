"""Role key files of a deployment: `blimp keys init DIR`, and loading them for a service.

A keys folder holds one file per role, `<role>.key` (64 hex digits, a 32-byte secret from
`secrets`), mode 0600 in a 0700 folder; an existing key is never overwritten. Where a service
finds its keys: `$BLIMP_KEYS` (a folder), which the installers write into /etc/blimp/blimp.env
and `blimp sim --secure` sets for its children. A folder holds only the keys its machine needs:
the vehicle the ground, controller and driver keys (to sign its own and check the others'), the
ground station the ground and telemetry keys.
"""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

from schemas.signing import KEY_BYTES, ROLES, RoleKey, SigningError

KEYS_ENV = "BLIMP_KEYS"
KEY_SUFFIX = ".key"


class KeyFileError(SigningError):
    """A keys folder or key file that cannot be used; the message is one line for the CLI."""


def key_path(folder: Path, role: str) -> Path:
    return folder / f"{role}{KEY_SUFFIX}"


def init_keys(folder: Path, roles: tuple[str, ...] = ROLES) -> list[Path]:
    """Make the missing role keys in `folder` (created 0700); returns the files made."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    made: list[Path] = []
    for role in roles:
        path = key_path(folder, role)
        if path.exists():
            continue
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(KEY_BYTES) + "\n")
        made.append(path)
    return made


def read_key(path: Path, role: str) -> RoleKey:
    mode = path.stat().st_mode
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise KeyFileError(f"{path} is readable by others (mode {stat.S_IMODE(mode):o}): "
                           f"chmod 600 {path}")
    text = path.read_text().strip()
    try:
        secret = bytes.fromhex(text)
    except ValueError:
        raise KeyFileError(f"{path}: not a hex key (made by `blimp keys init`)") from None
    try:
        return RoleKey(role, secret)
    except SigningError as exc:
        raise KeyFileError(f"{path}: {exc}") from None


def load_keys(folder: Path) -> dict[str, RoleKey]:
    """Every role key present in `folder`, by role."""
    if not folder.is_dir():
        raise KeyFileError(f"keys folder {folder} does not exist (make it: blimp keys init "
                           f"{folder})")
    return {role: read_key(key_path(folder, role), role) for role in ROLES
            if key_path(folder, role).is_file()}


def keys_folder(environ: dict[str, str] | None = None) -> Path | None:
    """The keys folder from `$BLIMP_KEYS`, or None (unsigned operation)."""
    value = (os.environ if environ is None else environ).get(KEYS_ENV, "").strip()
    return Path(value) if value else None
