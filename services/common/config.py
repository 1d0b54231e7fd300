"""Layered service configuration: pydantic defaults, then a TOML file from deploy/, then flags."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

C = TypeVar("C", bound=BaseModel)


class ConfigError(ValueError):
    """A configuration that cannot be used; the message is one line for the CLI."""


def first_error(exc: ValidationError) -> str:
    first = exc.errors()[0]
    loc = ".".join(str(x) for x in first["loc"]) or "(root)"
    return f"{loc}: {first['msg']}"


def parse_set(pairs: list[str] | None) -> dict[str, Any]:
    """`--set key=value` pairs; values are JSON when they parse as JSON, else strings.

    Dotted keys make nested tables: `--set pid.kp=0.1`.
    """
    out: dict[str, Any] = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise ConfigError(f"--set {pair!r}: expected KEY=VALUE")
        key, raw = pair.split("=", 1)
        try:
            value: Any = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        node = out
        *parents, leaf = key.strip().split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {pair!r}: {part!r} was already given a value")
        if isinstance(node.get(leaf), dict):
            raise ConfigError(f"--set {pair!r}: {key!r} was already given nested keys")
        node[leaf] = value
    return out


def _merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def read_toml(path: str | Path, error: type[Exception]) -> dict[str, Any]:
    """A TOML file's table; an unreadable, non-UTF-8 or invalid file raises `error` with a
    one-line reason naming the file (what the CLI prints after `error:`)."""
    try:
        return tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text ({exc.reason})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from exc


def load_layered(model: type[C], file: Path | None, flags: dict[str, Any],
                 overrides: dict[str, Any] | None = None) -> C:
    """defaults <- file <- flags (None values skipped) <- --set overrides."""
    data: dict[str, Any] = read_toml(file, ConfigError) if file is not None else {}
    data = _merge(data, {k: v for k, v in flags.items() if v is not None})
    data = _merge(data, overrides or {})
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        where = f"{file}: " if file is not None else ""
        raise ConfigError(f"{where}{first_error(exc)}") from exc
