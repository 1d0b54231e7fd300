"""Signed commands: who may sign which topic, the signature block, its MAC and the replay window.

In the manner of MAVLink 2 message signing (a shared secret per link, a 48-bit timestamp in
10 us units since 2015-01-01, strictly increasing per stream, a window for new streams), with
the full HMAC-SHA256 of the standard library instead of MAVLink's 48-bit truncated SHA-256.

- One secret key per role of a deployment (`ROLES`): the ground station (pilot commands,
  takeover, parameter sets), the controller (motor commands), the driver (IMU samples) and
  telemetry (read-only: it may sign nothing a receiver acts on).
- Which role may sign a topic comes from the topic table: every topic with `allowed_sources`
  is command-bearing, and each of its sources belongs to one role (`SOURCE_ROLE`). A topic
  added to the table with a source no role owns fails `signing_roles` (and a test) loudly.
- The signature travels beside the payload (a Zenoh attachment), so the message schemas do not
  change. Its block: magic, role code, key fingerprint, link id (the signer's 8-byte session),
  48-bit timestamp, MAC. The MAC covers the key expression, the role code, the fingerprint, the
  link id, the timestamp and the payload bytes, hence the header's source, session, sequence
  number and stamp; after decoding, the receiver checks that the header's source belongs to the
  signing role and that its session is the link id (`check_header`).
- Replay: per stream (role, fingerprint, link id) the timestamp must increase; a stream not seen
  before must not be older than `window_s` on the receiver's clock (MAVLink's one minute). The
  receiver's notion of time is its own clock only (unlike MAVLink, a received timestamp never
  moves it forward), so a key holder with a glitched clock cannot lock the others out. Streams
  are bounded in number; only those that fell out of the window are forgotten (a replay of
  them is refused by the window anyway).

Pure: no transport, no clock, no files. Times are passed in as Unix seconds.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field

from schemas.topics import Topic

ROLES = ("ground", "controller", "driver", "telemetry")
"""The roles of a deployment, one secret key each."""
ROLE_CODE = {"ground": 1, "controller": 2, "driver": 3, "telemetry": 4}
CODE_ROLE = {code: role for role, code in ROLE_CODE.items()}
SOURCE_ROLE = {"pilot": "ground", "mavlink": "ground", "ground": "ground", "stop": "ground",
               "controller": "controller", "driver": "driver"}
"""`header.source` (or a parameter request's `source`) -> the role whose key must sign it."""
SERVICE_ROLE = {"pilot": "ground", "mavlink": "ground", "param": "ground", "ground": "ground",
                "stop": "ground", "controller": "controller", "driver": "driver",
                "telemetry": "telemetry"}
"""The role whose key a service signs with."""

KEY_BYTES = 32
MAGIC = b"BS1"
_BLOCK = struct.Struct(">3sB4s8s6s32s")
SIGNATURE_BYTES = _BLOCK.size
"""54: magic 3, role 1, key fingerprint 4, link id 8, timestamp 6, HMAC-SHA256 32."""
EPOCH_UNIX_S = 1_420_070_400
"""2015-01-01T00:00:00Z, MAVLink 2's signing epoch."""
TICKS_PER_S = 100_000
"""Timestamps count 10 us ticks, as MAVLink's do."""
MAX_TIMESTAMP = 2**48 - 1
REPLAY_WINDOW_S = 60.0
MAX_STREAMS = 1024


class Refusal:
    """Why a signed topic's payload was refused, as a counter name (`<topic>.rejected.<kind>`)."""

    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad_signature"  # a signature block of the wrong size or magic
    UNKNOWN_KEY = "unknown_key"  # a role or key fingerprint this receiver does not hold
    BAD_MAC = "bad_mac"
    WRONG_ROLE = "wrong_role"  # a valid signature of a role not allowed on this topic/source
    WRONG_SESSION = "wrong_session"  # the header's session is not the signature's link id
    REPLAY = "replay"  # timestamp not newer than the stream's, or a new stream too old
    TOO_MANY_STREAMS = "too_many_streams"


class SigningError(ValueError):
    """A key or table that cannot be used; one line."""


@dataclass(frozen=True)
class RoleKey:
    role: str
    secret: bytes = field(repr=False)

    def __post_init__(self) -> None:
        if self.role not in ROLE_CODE:
            raise SigningError(f"unknown role {self.role!r}: one of {', '.join(ROLES)}")
        if len(self.secret) != KEY_BYTES:
            raise SigningError(f"a {self.role} key is {KEY_BYTES} bytes, not {len(self.secret)}")

    @property
    def fingerprint(self) -> bytes:
        """4 bytes naming this key (not the secret): another deployment's key is unknown_key."""
        return hashlib.sha256(b"blimp-key-id\x00" + self.secret).digest()[:4]


def signing_roles(topic: Topic) -> frozenset[str] | None:
    """Roles whose key may sign `topic`; None for an informational topic (no signature)."""
    if topic.allowed_sources is None:
        return None
    missing = sorted(s for s in topic.allowed_sources if s not in SOURCE_ROLE)
    if missing:
        raise SigningError(f"topic {topic.name}: source(s) {', '.join(missing)} belong to no "
                           "signing role (schemas.signing.SOURCE_ROLE)")
    return frozenset(SOURCE_ROLE[s] for s in topic.allowed_sources)


def timestamp_ticks(unix_s: float) -> int:
    return min(max(int((unix_s - EPOCH_UNIX_S) * TICKS_PER_S), 0), MAX_TIMESTAMP)


def compute_mac(secret: bytes, key_expr: str, role_code: int, fingerprint: bytes,
                link_id: bytes, timestamp: int, payload: bytes) -> bytes:
    key = key_expr.encode()
    message = b"".join((b"blimp-sign-v1\x00", struct.pack(">H", len(key)), key,
                        bytes((role_code,)), fingerprint, link_id,
                        timestamp.to_bytes(6, "big"), payload))
    return hmac.new(secret, message, hashlib.sha256).digest()


class Signer:
    """Signs one process's commands with its role's key; link id = its session (8 bytes)."""

    def __init__(self, key: RoleKey, link_id: bytes) -> None:
        if len(link_id) != 8:
            raise SigningError("a link id is 8 bytes (the 16-hex-digit session)")
        self.key, self.link_id = key, link_id
        self._last = -1

    def sign(self, key_expr: str, payload: bytes, now_unix_s: float) -> bytes:
        # Strictly increasing even within one 10 us tick or if the clock steps back.
        timestamp = max(timestamp_ticks(now_unix_s), self._last + 1)
        if timestamp > MAX_TIMESTAMP:
            raise SigningError("signing timestamp exhausted")
        self._last = timestamp
        code = ROLE_CODE[self.key.role]
        mac = compute_mac(self.key.secret, key_expr, code, self.key.fingerprint, self.link_id,
                          timestamp, payload)
        return _BLOCK.pack(MAGIC, code, self.key.fingerprint, self.link_id,
                           timestamp.to_bytes(6, "big"), mac)


@dataclass(frozen=True)
class Proof:
    """A verified signature: who signed (role), on which link (the signer's session)."""

    role: str
    session: str
    timestamp: int


@dataclass(frozen=True)
class Refused:
    kind: str
    reason: str


class Verifier:
    """Checks signatures against the keys it holds and keeps the per-stream replay state.

    Not thread-safe: the bus calls it under its own lock."""

    def __init__(self, keys: Iterable[RoleKey], window_s: float = REPLAY_WINDOW_S,
                 max_streams: int = MAX_STREAMS) -> None:
        self._keys = {(ROLE_CODE[k.role], k.fingerprint): k for k in keys}
        self.window_ticks = int(window_s * TICKS_PER_S)
        self.max_streams = max_streams
        self._streams: dict[tuple[int, bytes, bytes], int] = {}

    @property
    def roles(self) -> frozenset[str]:
        return frozenset(k.role for k in self._keys.values())

    @property
    def stream_count(self) -> int:
        return len(self._streams)

    def verify(self, key_expr: str, payload: bytes, signature: bytes | None,
               allowed_roles: frozenset[str], now_unix_s: float) -> Proof | Refused:
        if signature is None or len(signature) == 0:
            return Refused(Refusal.UNSIGNED, "no signature")
        if len(signature) != SIGNATURE_BYTES or signature[:3] != MAGIC:
            return Refused(Refusal.BAD_SIGNATURE, f"a signature block of {len(signature)} bytes")
        _magic, code, fingerprint, link_id, ts_bytes, mac = _BLOCK.unpack(signature)
        key = self._keys.get((code, fingerprint))
        if key is None:
            role = CODE_ROLE.get(code, f"code {code}")
            return Refused(Refusal.UNKNOWN_KEY, f"no {role} key {fingerprint.hex()} here")
        timestamp = int.from_bytes(ts_bytes, "big")
        expected = compute_mac(key.secret, key_expr, code, fingerprint, link_id, timestamp,
                               payload)
        if not hmac.compare_digest(expected, mac):
            return Refused(Refusal.BAD_MAC, f"MAC does not match ({key.role} key)")
        if key.role not in allowed_roles:
            return Refused(Refusal.WRONG_ROLE,
                           f"signed by {key.role}; needs {', '.join(sorted(allowed_roles))}")
        return self._fresh((code, fingerprint, link_id), key.role, timestamp, now_unix_s)

    def _fresh(self, stream: tuple[int, bytes, bytes], role: str, timestamp: int,
               now_unix_s: float) -> Proof | Refused:
        now = timestamp_ticks(now_unix_s)
        last = self._streams.get(stream)
        if last is not None:
            if timestamp <= last:
                return Refused(Refusal.REPLAY, f"timestamp {timestamp} <= the stream's {last}")
        else:
            if timestamp < now - self.window_ticks:
                return Refused(Refusal.REPLAY, f"a new stream {(now - timestamp) / TICKS_PER_S:.0f}"
                                               " s old")
            if len(self._streams) >= self.max_streams and not self._forget_one(now):
                return Refused(Refusal.TOO_MANY_STREAMS, f"{len(self._streams)} live streams")
        self._streams[stream] = timestamp
        return Proof(role, stream[2].hex(), timestamp)

    def _forget_one(self, now: int) -> bool:
        """Forget a stream whose last timestamp left the window (its replays are refused by the
        window rule); False if every stream is recent."""
        oldest = min(self._streams, key=self._streams.__getitem__)
        if self._streams[oldest] >= now - self.window_ticks:
            return False
        del self._streams[oldest]
        return True


def check_header(proof: Proof, source: str | None, session: str | None) -> Refused | None:
    """The decoded message's own claims must be the signer's: its source belongs to the signing
    role, and its session (when it has one) is the signature's link id."""
    if source is None or SOURCE_ROLE.get(source) != proof.role:
        return Refused(Refusal.WRONG_ROLE, f"source {source!r} signed with the {proof.role} key")
    if session is not None and session != proof.session:
        return Refused(Refusal.WRONG_SESSION,
                       f"session {session} signed on link {proof.session}")
    return None
