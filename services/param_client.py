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
    from services.cli.common import service_signing
    from services.common.bus import ZenohBus
    from services.common.zenoh_config import build_config

    signing = service_signing("param")
    with ZenohBus(build_config(settings), vehicle_id) as bus:
        bus.signing = signing
        replies = bus.query(CONTROLLER_PARAMS.key(vehicle_id), json.dumps(body).encode(),
                            timeout_s)
    if not replies:
        hint = ("" if settings.connect or settings.config_file else
                " (no blimp sim session found for it: start `blimp sim` or pass --connect)")
        raise ParamRefused(f"no controller answered for vehicle {vehicle_id!r}{hint}")
    reply = ParamReply.model_validate_json(replies[0])
    if not reply.ok:
        raise ParamRefused(f"refused: {reply.error}")
    return dict(reply.values)
