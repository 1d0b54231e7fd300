"""Strict encoding and decoding of messages: JSON bytes in, a validated model or a reason out.

Strict means: a size limit checked before any parsing; duplicate object keys rejected (JSON
parsers keep the last silently, so `{"arm": false, "arm": true}` would mean whatever the reader's
parser picks); NaN/Infinity literals rejected; pydantic strict mode, so no string is coerced to a
number or a boolean (`"1.0"` is not a stick value, `"on"` is not `true`); unknown fields and other
schema versions rejected; every header must carry its session explicitly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from schemas.common import SCHEMA_VERSION

M = TypeVar("M", bound=BaseModel)


class RejectKind:
    """Why a payload was rejected, as a short counter name."""

    OVERSIZED = "oversized"
    KEY = "key"  # a wildcard or otherwise non-canonical key expression
    MALFORMED = "malformed"  # not JSON (or NaN/Infinity literals, too deep)
    DUPLICATE_KEY = "duplicate_key"
    INVALID = "invalid"  # JSON, but not the topic's model (types, ranges, unknown fields)
    VERSION = "version"


@dataclass(frozen=True)
class DecodeError:
    """Why a payload was rejected (one line, safe to log) and its kind (a counter name)."""

    reason: str
    kind: str = RejectKind.INVALID


class _DuplicateKey(ValueError):
    pass


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def _no_constants(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


def encode(message: BaseModel) -> bytes:
    return message.model_dump_json().encode()


def decode(model: type[M], payload: bytes, max_bytes: int | None = None) -> M | DecodeError:
    """Validate `payload` as `model`; never raises on bad input."""
    name = model.__name__
    if max_bytes is not None and len(payload) > max_bytes:
        return DecodeError(f"{name}: {len(payload)} bytes > {max_bytes}", RejectKind.OVERSIZED)
    try:
        # A first, structural pass: duplicate keys and non-numbers, which pydantic accepts.
        parsed = json.loads(payload, object_pairs_hook=_no_duplicates,
                            parse_constant=_no_constants)
    except _DuplicateKey as exc:
        return DecodeError(f"{name}: duplicate key {exc.args[0]!r}", RejectKind.DUPLICATE_KEY)
    except (ValueError, TypeError, RecursionError) as exc:
        text = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        return DecodeError(f"{name}: not JSON: {text}", RejectKind.MALFORMED)
    # Another schema version is refused as such before its fields are judged by this version's
    # model (a version-1 status has `mode` and `armed`: "version", not "unknown field").
    version = parsed.get("header", {}).get("schema_version") if isinstance(parsed, dict) else None
    if isinstance(version, int) and not isinstance(version, bool) and version != SCHEMA_VERSION:
        return DecodeError(f"{name}: schema_version {version} != {SCHEMA_VERSION}",
                           RejectKind.VERSION)
    try:
        message = model.model_validate_json(payload, strict=True)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "(root)"
        return DecodeError(f"{name}: {loc}: {first['msg']}", RejectKind.INVALID)
    except Exception as exc:  # noqa: BLE001 - a decoder must not raise into a service loop
        return DecodeError(f"{name}: {type(exc).__name__}: {exc}", RejectKind.INVALID)
    header = getattr(message, "header", None)
    if header is not None:
        if header.schema_version != SCHEMA_VERSION:
            return DecodeError(
                f"{name}: schema_version {header.schema_version} != {SCHEMA_VERSION}",
                RejectKind.VERSION,
            )
        if "session" not in header.model_fields_set:
            # The field has a default for the producer's convenience; on the wire it is required
            # (a missing one would otherwise take the *receiver's* session).
            return DecodeError(f"{name}: header.session: Field required", RejectKind.INVALID)
    return message
