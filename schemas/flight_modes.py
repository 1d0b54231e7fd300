"""The one flight-mode table: one row per flight mode, everything else derives from it.

A row says what the mode is called on the wire (the `Mode` enum of schemas.common is built from
this table), which law flies it (a module of services/controller/laws/ exposing `LAW`, a class
implementing the `FlightMode` lifecycle), which parameter sections configure it, whether a pilot
or a ground station may select it, and how each input names it: the MAVLink custom-mode numbers
and the names ground stations show for them, the joystick layout field, the keyboard key and the
maneuver-file token. The maps of services/pilot (keyboard, joystick, script), services/mavlink
(mode numbers) and services/controller (law table) are computed from these rows; a test proves
it (tests/controller/test_mode_table.py). Adding a flight mode: one law file, one row here.

Arming (disarmed | armed) and failsafe (a cause, or none) are not flight modes: they are the
vehicle state's other two parts (ArmingState and FailsafeState in schemas.common).

Plain data (no import from services): this module is part of the wire contract.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FlightModeRow:
    """One flight mode."""

    name: str
    """Enum member name (upper case)."""
    wire: str
    """The value on the wire (PilotCommand.mode_request, ControllerStatus.flight_mode)."""
    law: str
    """Module in services/controller/laws/ whose `LAW` flies it."""
    sections: tuple[str, ...]
    """Parameter sections its law is configured from (a live set re-configures it)."""
    selectable: bool
    """A pilot, a maneuver file or a ground station may select it."""
    blimp_number: int
    """HEARTBEAT.custom_mode with the ArduPilot-Blimp identity (0-4 are Blimp's own)."""
    blimp_gcs_name: str
    """What a ground station that knows ArduPilot Blimp shows for that number ("" = none)."""
    copter_number: int
    """HEARTBEAT.custom_mode with the ArduCopter identity (for QGroundControl's joystick)."""
    copter_gcs_name: str
    joystick_button: str
    """The JoystickLayout field of its mode button."""
    keyboard_key: str
    """The keyboard pilot's key for it."""
    script_token: str
    """`mode=<token>` in a maneuver file."""
    summary: str


FLIGHT_MODE_TABLE: tuple[FlightModeRow, ...] = (
    FlightModeRow("MANUAL", "manual", "manual", ("balancing",), True,
                  1, "MANUAL", 1, "ACRO", "mode_manual", "1", "manual",
                  "sticks mixed straight to the motors (the paper's unassisted baseline)"),
    FlightModeRow("ASSIST", "assist", "assist", ("balancing", "stabiliser"), True,
                  100, "", 16, "POSHOLD", "mode_assist", "2", "assist",
                  "the paper's hybrid controller: PID then bang-bang inside each window"),
    FlightModeRow("ASSIST_RATE", "assist_rate", "assist_rate",
                  ("assist_rate", "balancing", "stabiliser", "transfer"), True,
                  101, "", 5, "LOITER", "mode_assist_rate", "4", "assist_rate",
                  "ASSIST with the yaw stick as a turn-rate request inside the window"),
    FlightModeRow("ASSIST_TURN", "assist_turn", "assist_turn",
                  ("turn", "balancing", "stabiliser", "transfer"), True,
                  102, "", 0, "STABILIZE", "mode_assist_turn", "5", "assist_turn",
                  "the default: a turn-rate stick map, feedback inside the windows"),
    FlightModeRow("CONTINUOUS", "continuous", "continuous", ("continuous", "transfer"), True,
                  2, "VELOCITY", 2, "ALT_HOLD", "mode_continuous", "3", "continuous",
                  "an always-on conventional stabiliser (the peer to beat)"),
)

DEFAULT_FLIGHT_MODE_WIRE = "assist_turn"
"""The flight mode selected at start: the assisted law a person can turn with."""


def check_table(table: tuple[FlightModeRow, ...]) -> None:
    """Every name, number, key, button and token is used by one row only."""
    for field in ("name", "wire", "blimp_number", "copter_number", "joystick_button",
                  "keyboard_key", "script_token", "law"):
        values = [getattr(r, field) for r in table]
        if len(set(values)) != len(values):
            raise ValueError(f"flight-mode table: {field} is not unique: {values}")


check_table(FLIGHT_MODE_TABLE)
