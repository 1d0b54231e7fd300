"""Which ControllerStatus fields the dashboard plots, read from the schema: enum fields become
state lanes, numbers scalars, optional numbers scalars logged only when present. A field added to
the schema is plotted with no change in the dashboards."""

from __future__ import annotations

import enum
import types
import typing

from schemas.controller import ControllerStatus

_LANE_ONLY: tuple[str, ...] = ()
"""Booleans shown as a lane, not as a 0/1 scalar (none: arming is an enum field now)."""


def _status_fields() -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """(enum fields, always-present numbers, optional numbers) of ControllerStatus."""
    states, numbers, optional = [], [], []
    for name, info in ControllerStatus.model_fields.items():
        annotation = info.annotation
        args = typing.get_args(annotation)
        is_optional = typing.get_origin(annotation) in (typing.Union, types.UnionType) and \
            type(None) in args
        base = next((a for a in args if a is not type(None)), annotation) if is_optional \
            else annotation
        if typing.get_origin(base) is typing.Annotated:
            base = typing.get_args(base)[0]
        if name in _LANE_ONLY:
            continue
        if isinstance(base, type) and issubclass(base, enum.Enum):
            states.append(name)
        elif base in (float, int, bool):
            (optional if is_optional else numbers).append(name)
    return tuple(states), tuple(numbers), tuple(optional)


STATUS_STATE_FIELDS, STATUS_SCALAR_FIELDS, STATUS_OPTIONAL_FIELDS = _status_fields()
"""Lanes (enums: flight_mode, arming, failsafe, window_phase), scalars, and scalars that may be
absent (None)."""
