"""Heartbeats: each service says it is alive, what it is doing and what it counted."""

from __future__ import annotations

import enum

from pydantic import Field

from schemas.common import Frozen, Header, NonNegative, ServiceName


class ServiceState(enum.StrEnum):
    STARTING = "starting"
    RUNNING = "running"
    DEGRADED = "degraded"
    STOPPING = "stopping"


class Heartbeat(Frozen):
    """Published at 1 Hz (and once on start and stop) by every service."""

    header: Header
    service: ServiceName
    state: ServiceState
    uptime_s: NonNegative
    counters: dict[str, int] = Field(
        default_factory=dict,
        description="Monotonic counters: messages received/published/rejected per topic, overruns.",
    )
