"""Pilot input: what the ground station's stick, keyboard, script or synthetic pilot commands."""

from __future__ import annotations

from pydantic import Field

from schemas.common import Frozen, Header, Mode, Norm


class PilotCommand(Frozen):
    """Normalised sticks and buttons, published at a fixed 50 Hz and at once on change.

    Sticks are after the pilot-side mapping (deadband, expo, rate limit), body axes FRD.
    """

    header: Header
    surge_norm: Norm = Field(0.0, description="Forward (+) / backward (-) in [-1, 1].")
    sway_norm: Norm = Field(0.0, description="Right (+) / left (-) in [-1, 1].")
    heave_norm: Norm = Field(0.0, description="Up (+) / down (-) in [-1, 1] (note: up is -z).")
    yaw_norm: Norm = Field(
        0.0, description="Yaw right, nose clockwise seen from above (+), in [-1, 1]."
    )
    arm: bool = Field(False, description="Arm button held: request arming.")
    disarm: bool = Field(False, description="Disarm button held: motors neutral at once.")
    takeover: bool = Field(
        False,
        description="Take over from the pilot the vehicle follows (an explicit, logged act; "
        "accepted only with the sticks centred).",
    )
    mode_request: Mode | None = Field(
        None,
        description="Requested flight mode (MANUAL, ASSIST, ASSIST_RATE or CONTINUOUS), or none.",
    )
