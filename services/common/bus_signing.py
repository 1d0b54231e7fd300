"""A bus's signing: signs what this process publishes on command-bearing topics and verifies
what it receives on them, before decoding (`services.common.bus._BusBase` calls it).

The pure rules (MAC, replay window, who may sign what) are `schemas.signing`; this wrapper adds
the lock (several subscription threads verify at once), the wall clock (signing timestamps are
Unix time, as MAVLink's are) and the service's keys. A bus without a `BusSigning` runs unsigned:
it signs nothing and accepts unsigned commands (a local `blimp sim`); a bus with one refuses
every unsigned, forged, replayed or wrongly signed command, counted by kind.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from schemas.common import PROCESS_SESSION
from schemas.signing import (
    SERVICE_ROLE,
    Proof,
    Refused,
    RoleKey,
    Signer,
    Verifier,
    check_header,
    signing_roles,
)
from schemas.topics import Topic, topic_for_key
from services.common.keys import KeyFileError, keys_folder, load_keys

log = logging.getLogger("signing")
UNSIGNED_WARNING = ("commands are NOT signed: any process that reaches this bus may command "
                    "(set BLIMP_KEYS to a folder made by `blimp keys init`)")


class BusSigning:
    """Sign with `own` (None: this process commands nothing) and verify with `keys`."""

    def __init__(self, own: RoleKey | None, keys: dict[str, RoleKey],
                 clock: Callable[[], float] = time.time, session: str = PROCESS_SESSION) -> None:
        self.signer = Signer(own, bytes.fromhex(session)) if own is not None else None
        self.verifier = Verifier(keys.values())
        self.clock = clock
        self._lock = threading.Lock()

    @property
    def role(self) -> str | None:
        return self.signer.key.role if self.signer is not None else None

    def sign(self, topic: Topic | None, key_expr: str, payload: bytes) -> bytes | None:
        """The signature block for a command-bearing topic, else None."""
        if self.signer is None or topic is None or signing_roles(topic) is None:
            return None
        with self._lock:
            return self.signer.sign(key_expr, payload, self.clock())

    def sign_key(self, key_expr: str, payload: bytes) -> bytes | None:
        return self.sign(topic_for_key(key_expr), key_expr, payload)

    def verify(self, topic: Topic | None, key_expr: str, payload: bytes,
               signature: bytes | None) -> Proof | Refused | None:
        """None: nothing to check (an informational topic); else the proof or the refusal."""
        roles = signing_roles(topic) if topic is not None else None
        if roles is None:
            return None
        with self._lock:
            return self.verifier.verify(key_expr, payload, signature, roles, self.clock())

    @staticmethod
    def check_message(proof: Proof, message: object) -> Refused | None:
        header = getattr(message, "header", None)
        if header is not None:
            return check_header(proof, header.source, header.session)
        return check_header(proof, getattr(message, "source", None), None)


def signing_for(service: str, environ: dict[str, str] | None = None) -> BusSigning | None:
    """The service's signing from `$BLIMP_KEYS`; None when it is not set (unsigned)."""
    folder = keys_folder(environ)
    if folder is None:
        return None  # the caller warns (at the service's start)
    keys = load_keys(folder)
    role = SERVICE_ROLE.get(service)
    own = keys.get(role) if role is not None else None
    if role is not None and own is None:
        raise KeyFileError(f"{service}: the {role} key is not in {folder} "
                           f"(blimp keys init makes it)")
    log.info("%s: commands signed with the %s key; verifying with %s", service, role,
             ", ".join(sorted(keys)) or "no key")
    return BusSigning(own, keys)
