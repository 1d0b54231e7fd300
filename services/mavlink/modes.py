"""Who the bridge says the vehicle is, and how the controller's modes map to MAVLink numbers.

Pure: no zenoh, no pymavlink, no clock. MAVLink carries a flight mode as HEARTBEAT.custom_mode,
whose meaning a ground station looks up from (autopilot, vehicle type). The numbers below are
chosen so a ground station that knows that pair shows the truest name it has:

- identity `blimp` (default): ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA = 3), MAV_TYPE_AIRSHIP (7),
  ArduPilot Blimp's mode numbers (Blimp/mode.h: 0 LAND, 1 MANUAL, 2 VELOCITY, 3 LOITER, 4 RTL).
  MANUAL is Blimp's MANUAL (sticks to the mixer), CONTINUOUS is VELOCITY's peer (an always-on
  stabiliser); a vehicle in failsafe (armed, motors neutral) is reported as LAND (Blimp's
  failsafe action: actuators stopped).
  ASSIST, ASSIST_RATE and ASSIST_TURN have no Blimp number: they get 100, 101 and 102, which
  no Blimp table lists, so a ground station shows a number rather than a wrong name.
- identity `copter`: ArduPilot + MAV_TYPE_QUADROTOR with ArduCopter's numbers, for
  QGroundControl's joystick (its ArduPilot plugin covers copter, plane, rover and sub types,
  not AIRSHIP; see README "Ground stations (MAVLink)"). The price: QGC names ASSIST_TURN (the
  default) "Stabilize", MANUAL "Acro", CONTINUOUS "AltHold", ASSIST_RATE "Loiter", ASSIST
  "PosHold", a failsafe "Land", and draws a quad.
The numbers and names of the flight modes are the flight-mode table's (schemas/flight_modes.py);
only the failsafe's number is the identity's own.
"""

from __future__ import annotations

from dataclasses import dataclass

from schemas.common import Mode
from schemas.flight_modes import FLIGHT_MODE_TABLE, FlightModeRow

MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_QUADROTOR = 2
MAV_TYPE_AIRSHIP = 7

FLIGHT_MODES = tuple(Mode(r.wire) for r in FLIGHT_MODE_TABLE if r.selectable)
"""The modes a ground station may select (from the flight-mode table)."""


@dataclass(frozen=True)
class Identity:
    """What the HEARTBEAT says, and the custom-mode number of each controller mode."""

    name: str
    autopilot: int
    vehicle_type: int
    mode_numbers: dict[Mode, int]
    """Custom mode per flight mode (a disarmed vehicle reports the flight mode it will arm into,
    as ArduPilot does)."""
    failsafe_number: int
    """Custom mode reported while armed in failsafe (LAND: motors stopped)."""
    mode_names: dict[int, str]
    """What a ground station that knows (autopilot, type) calls each number (pymavlink's table)."""
    z_centre_500: bool
    """MANUAL_CONTROL.z as a throttle 0..1000 with 500 = neutral (QGC's ArduPilot plugins) instead
    of the message's own -1000..1000 with 0 = neutral."""

    def custom_mode(self, flight_mode: Mode, in_failsafe: bool = False) -> int:
        """The number to report for the vehicle's flight mode (the failsafe's while in one)."""
        return self.failsafe_number if in_failsafe else self.mode_numbers[flight_mode]

    def requested_mode(self, custom_mode: int) -> Mode | None:
        """The flight mode a ground station asks for with `custom_mode`, or None if it is not one
        a pilot may select (the failsafe's number, unknown numbers)."""
        for mode in FLIGHT_MODES:
            if self.mode_numbers[mode] == custom_mode:
                return mode
        return None

    def gcs_name(self, flight_mode: Mode, in_failsafe: bool = False) -> str:
        number = self.custom_mode(flight_mode, in_failsafe)
        return self.mode_names.get(number, f"Mode({number})")


def _numbers(table: tuple[FlightModeRow, ...], copter: bool) -> dict[Mode, int]:
    return {Mode(r.wire): r.copter_number if copter else r.blimp_number for r in table}


def _names(table: tuple[FlightModeRow, ...], copter: bool, base: dict[int, str]
           ) -> dict[int, str]:
    """The ground station's names: its own table, plus the rows' names for their numbers."""
    names = dict(base)
    for r in table:
        number, name = (r.copter_number, r.copter_gcs_name) if copter else (
            r.blimp_number, r.blimp_gcs_name)
        if name:
            names[number] = name
    return names


BLIMP = Identity(
    name="blimp",
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=MAV_TYPE_AIRSHIP,
    mode_numbers=_numbers(FLIGHT_MODE_TABLE, copter=False),
    failsafe_number=0,
    mode_names=_names(FLIGHT_MODE_TABLE, False, {0: "LAND", 3: "LOITER", 4: "RTL", 5: "AUTO",
                                                 6: "HOLD"}),
    z_centre_500=False,
)

COPTER = Identity(
    name="copter",
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=MAV_TYPE_QUADROTOR,
    mode_numbers=_numbers(FLIGHT_MODE_TABLE, copter=True),
    failsafe_number=9,
    mode_names=_names(FLIGHT_MODE_TABLE, True, {3: "AUTO", 4: "GUIDED", 6: "RTL", 9: "LAND"}),
    z_centre_500=True,
)

IDENTITIES = {i.name: i for i in (BLIMP, COPTER)}


def identity(name: str) -> Identity:
    try:
        return IDENTITIES[name]
    except KeyError:
        raise ValueError(f"identity {name!r}: use {' or '.join(IDENTITIES)}") from None
