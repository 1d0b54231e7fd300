"""Strict encoding and decoding of messages: JSON bytes in, a validated model or a reason out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from schemas.common import SCHEMA_VERSION

M = TypeVar("M", bound=BaseModel)


@dataclass(frozen=True)
class DecodeError:
    """Why a payload was rejected (one line, safe to log)."""

    reason: str


def encode(message: BaseModel) -> bytes:
    return message.model_dump_json().encode()


def decode(model: type[M], payload: bytes) -> M | DecodeError:
    """Validate `payload` as `model`; never raises on bad input."""
    try:
        message = model.model_validate_json(payload)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "(root)"
        return DecodeError(f"{model.__name__}: {loc}: {first['msg']}")
    except Exception as exc:  # noqa: BLE001 - a decoder must not raise into a service loop
        return DecodeError(f"{model.__name__}: {type(exc).__name__}: {exc}")
    header = getattr(message, "header", None)
    if header is not None and header.schema_version != SCHEMA_VERSION:
        return DecodeError(
            f"{model.__name__}: schema_version {header.schema_version} != {SCHEMA_VERSION}"
        )
    return message
