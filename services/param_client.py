"""Client side of the controller's parameter queryable: `blimp param get/set` as a function."""

from __future__ import annotations

import json
from typing import Any


class ParamRefused(RuntimeError):
    """No controller answered, or it refused the change; the message is one line."""


def query_params(vehicle_id: str, settings: Any, body: dict[str, Any],
                 timeout_s: float = 3.0) -> dict[str, Any]:
    """Send one get/set query to the vehicle's controller; its parameter values after it."""
    from schemas.params import ParamReply
    from schemas.topics import CONTROLLER_PARAMS
    from services.common.bus import ZenohBus
    from services.common.zenoh_config import build_config

    with ZenohBus(build_config(settings), vehicle_id) as bus:
        replies = bus.query(CONTROLLER_PARAMS.key(vehicle_id), json.dumps(body).encode(),
                            timeout_s)
    if not replies:
        hint = ("" if settings.connect else
                " (no blimp sim session found for it: start `blimp sim` or pass --connect)")
        raise ParamRefused(f"no controller answered for vehicle {vehicle_id!r}{hint}")
    reply = ParamReply.model_validate_json(replies[0])
    if not reply.ok:
        raise ParamRefused(f"refused: {reply.error}")
    return dict(reply.values)


LIST_COLUMNS = ("name", "value", "unit", "bounds", "armed", "meaning")
"""`blimp param list`: `armed` says whether a set may change the value while armed."""


def _shown(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _first_sentence(text: str) -> str:
    head, dot, _ = text.partition(". ")
    return head + "." if dot else text


def param_table(values: dict[str, Any]) -> str:
    """One line per parameter: name, value, unit, bounds, may change while armed, meaning.

    Values come from the controller; what each one declares comes from this release's
    parameter table (a name it does not know, from a newer controller, shows "?")."""
    from services.controller.params import PARAM_INFO

    rows = [LIST_COLUMNS]
    for name, value in values.items():
        info = PARAM_INFO.get(name)
        if info is None:
            rows.append((name, _shown(value), "?", "?", "?", "(not known to this blimp)"))
            continue
        rows.append((name, _shown(value), info.unit or "-", info.bounds,
                     "yes" if info.changeable_while_armed else "no",
                     _first_sentence(info.meaning)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(LIST_COLUMNS) - 1)]
    return "\n".join("  ".join([*(c.ljust(w) for c, w in zip(r, widths, strict=False)), r[-1]])
                     .rstrip() for r in rows)


def default_values() -> dict[str, Any]:
    from services.controller.params import ControllerParams, param_values

    return param_values(ControllerParams())
