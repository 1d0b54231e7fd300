"""A Zenoh session in router mode, for sessions across machines (zenohd is not on PyPI)."""

from __future__ import annotations

import logging

from schemas.health import ServiceState
from services.common.bus import Bus
from services.common.runtime import ServiceRuntime

log = logging.getLogger("router")


def run(bus: Bus, runtime: ServiceRuntime, listen: tuple[str, ...]) -> int:
    runtime.start()
    runtime.set_state(ServiceState.RUNNING)
    log.info("router listening on %s", ", ".join(listen) or "the config file's endpoints")
    try:
        while not runtime.stop.wait(0.2):
            pass
        return 0
    finally:
        runtime.shutdown()
