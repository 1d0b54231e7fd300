"""What a runtime parameter declares beside its type and bounds: its unit and whether it may
change while the vehicle is armed, written once in its pydantic field (`json_schema_extra=meta(
...)`, so the JSON Schema carries it) and read back with the bounds as `ParamInfo`: what `blimp
param list`, the MAVLink bridge and the armed lock read.

Pure: pydantic only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel
from pydantic.fields import FieldInfo


def meta(unit: str, *, changeable_while_armed: bool = True) -> dict[str, Any]:
    """What a parameter declares beside its bounds, in its JSON Schema (`json_schema_extra`):
    its unit ("" for a switch or a named choice; "stick" is the normalised stick, -1..1;
    "fraction" is dimensionless) and whether a set may change it while the vehicle is armed."""
    return {"unit": unit, "changeable_while_armed": changeable_while_armed}


@dataclass(frozen=True)
class ParamInfo:
    """What one parameter declares: read from its pydantic field, never written twice."""

    name: str
    default: Any
    unit: str
    meaning: str
    changeable_while_armed: bool
    lower: float | None = None
    lower_inclusive: bool = True
    upper: float | None = None
    upper_inclusive: bool = True
    choices: tuple[str, ...] = ()
    """A parameter with named values: its values, in order."""
    is_bool: bool = False

    @property
    def bounds(self) -> str:
        """The allowed values in one short text: "[0, 2]", "(0, 5]", "repeat|literal"."""
        if self.choices:
            return "|".join(self.choices)
        if self.is_bool:
            return "true|false"
        low = "(-inf" if self.lower is None else ("[" if self.lower_inclusive else "(") + \
            f"{self.lower:g}"
        high = "inf)" if self.upper is None else f"{self.upper:g}" + \
            ("]" if self.upper_inclusive else ")")
        return f"{low}, {high}"


def field_info(name: str, field: FieldInfo) -> ParamInfo:
    extra = field.json_schema_extra
    if not isinstance(extra, dict) or "unit" not in extra:
        raise TypeError(f"{name}: declare its unit and armed rule with json_schema_extra=meta(...)")
    common: dict[str, Any] = dict(
        name=name, default=field.default, unit=str(extra["unit"]),
        meaning=field.description or "",
        changeable_while_armed=bool(extra.get("changeable_while_armed", True)))
    if get_origin(field.annotation) is Literal:
        return ParamInfo(**common, choices=tuple(str(c) for c in get_args(field.annotation)))
    if field.annotation is bool:
        return ParamInfo(**common, is_bool=True)
    bounds: dict[str, Any] = {}
    for bound in field.metadata:
        if isinstance(bound, Ge):
            bounds.update(lower=float(bound.ge), lower_inclusive=True)
        elif isinstance(bound, Gt):
            bounds.update(lower=float(bound.gt), lower_inclusive=False)
        elif isinstance(bound, Le):
            bounds.update(upper=float(bound.le), upper_inclusive=True)
        elif isinstance(bound, Lt):
            bounds.update(upper=float(bound.lt), upper_inclusive=False)
    return ParamInfo(**common, **bounds)


def declarations(model: type[BaseModel]) -> dict[str, ParamInfo]:
    """Every field of every section of `model` (a model of section models), by `section.field`."""
    return {
        f"{section}.{name}": field_info(f"{section}.{name}", field)
        for section, outer in model.model_fields.items()
        for name, field in outer.annotation.model_fields.items()  # type: ignore[union-attr]
    }
