"""The pilot's sticks and buttons (one type, before and after mapping) and the protocol every
source follows."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from schemas.common import Mode
from schemas.controller import ControllerStatus
from schemas.flight_modes import FLIGHT_MODE_TABLE, FlightModeRow
from schemas.truth import VehicleTruth


def pilot_modes(table: tuple[FlightModeRow, ...] = FLIGHT_MODE_TABLE) -> tuple[Mode, ...]:
    """The flight modes a pilot may request: the table's selectable rows, in its order."""
    return tuple(Mode(r.wire) for r in table if r.selectable)


PILOT_MODES: tuple[Mode, ...] = pilot_modes()
"""The modes a pilot may request (arming and failsafe are not modes: the controller's)."""


@dataclass(frozen=True, slots=True)
class Sticks:
    """One sample of the pilot's sticks and buttons: what a source returns (raw, before
    deadband, expo, scale and rate limit) and what `StickMapper` makes of it (mapped). The fields
    are `schemas.pilot.PilotCommand`'s, the wire message, without its header and takeover.

    Axes are normalised to [-1, 1] in body FRD terms as the pilot means them: surge forward (+),
    sway right (+), heave up (+), yaw nose-right (+). Buttons are levels (held = True), not edges.
    A raw sample may be out of range or non-finite: the mapper clamps or zeroes it.
    """

    surge_norm: float = 0.0
    sway_norm: float = 0.0
    heave_norm: float = 0.0
    yaw_norm: float = 0.0
    arm: bool = False
    disarm: bool = False
    mode_request: Mode | None = None

    @classmethod
    def neutral(cls) -> Sticks:
        """Sticks centred, no button held: what a lost or idle input must send."""
        return cls()

    def is_neutral(self) -> bool:
        """True when every axis is exactly zero and no button is held."""
        return self == Sticks()

    @property
    def axes(self) -> tuple[float, float, float, float]:
        """(surge, sway, heave, yaw): the controller's `StickAxes`."""
        return (self.surge_norm, self.sway_norm, self.heave_norm, self.yaw_norm)


@runtime_checkable
class PilotSource(Protocol):
    """A pilot input the service polls at its publish rate, on its own (explicit) clock."""

    def poll(self, t_s: float) -> Sticks | None:
        """The input at time `t_s` (s, the caller's monotonic clock); None once the source ended."""
        ...

    def close(self) -> None:
        """Release the device or terminal; safe to call more than once."""
        ...


# What a source may do beyond `PilotSource`; the pilot service asks with isinstance.
@runtime_checkable
class SeesTheVehicle(Protocol):
    """A source shown the vehicle's true state (the synthetic pilots): the pilot service
    subscribes to the sim's truth for it and hands each sample to `observe` on arrival."""

    def observe(self, state: VehicleTruth, t_s: float | None = None) -> None: ...


@runtime_checkable
class ShowsStatus(Protocol):
    """A source that shows its pilot the controller's status (the keyboard's terminal UI)."""

    def observe_status(self, status: ControllerStatus) -> None: ...


@runtime_checkable
class FliesThroughARing(Protocol):
    """A source whose task is passing a ring (the synthetic pilots)."""

    @property
    def passed_t_s(self) -> float | None:
        """When (s, the poll clock) the pilot passed the ring, or None while it has not."""
        ...
