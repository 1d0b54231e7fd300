"""Runtime parameter protocol: get and set the controller's parameters through a queryable."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from schemas.common import Frozen


class ParamRequest(Frozen):
    """A get (values empty) or a set (values given) of named parameters."""

    op: str = Field(pattern=r"^(get|set)$")
    values: dict[str, Any] = Field(default_factory=dict, description="Name to new value, for set.")


class ParamReply(Frozen):
    ok: bool
    values: dict[str, Any] = Field(default_factory=dict, description="All parameters after the op.")
    error: str | None = Field(None, description="Why a set was refused; nothing was changed.")
