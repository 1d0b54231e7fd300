"""Who the bridge says the vehicle is, and how the controller's modes map to MAVLink numbers.

Pure: no zenoh, no pymavlink, no clock. MAVLink carries a flight mode as HEARTBEAT.custom_mode,
whose meaning a ground station looks up from (autopilot, vehicle type). The numbers below are
chosen so a ground station that knows that pair shows the truest name it has:

- identity `blimp` (default): ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA = 3), MAV_TYPE_AIRSHIP (7),
  ArduPilot Blimp's mode numbers (Blimp/mode.h: 0 LAND, 1 MANUAL, 2 VELOCITY, 3 LOITER, 4 RTL).
  MANUAL is Blimp's MANUAL (sticks to the mixer), CONTINUOUS is VELOCITY's peer (an always-on
  stabiliser), FAILSAFE is reported as LAND (Blimp's failsafe action: actuators stopped).
  ASSIST, ASSIST_RATE and ASSIST_TURN have no Blimp number: they get 100, 101 and 102, which
  no Blimp table lists, so a ground station shows a number rather than a wrong name.
- identity `copter`: ArduPilot + MAV_TYPE_QUADROTOR with ArduCopter's numbers, for
  QGroundControl's joystick (its ArduPilot plugin covers copter, plane, rover and sub types,
  not AIRSHIP; see README "Ground stations (MAVLink)"). The price: QGC names ASSIST_TURN (the
  default) "Stabilize", MANUAL "Acro", CONTINUOUS "AltHold", ASSIST_RATE "Loiter", ASSIST
  "PosHold", FAILSAFE "Land", and draws a quad.
"""

from __future__ import annotations

from dataclasses import dataclass

from schemas.common import Mode

MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_QUADROTOR = 2
MAV_TYPE_AIRSHIP = 7

FLIGHT_MODES = tuple(m for m in Mode if m not in (Mode.DISARMED, Mode.FAILSAFE))
"""The modes a ground station may select (DISARMED and FAILSAFE are the controller's); from the
enum, so a new flight mode without a number below fails the unit tests, not a flight."""


@dataclass(frozen=True)
class Identity:
    """What the HEARTBEAT says, and the custom-mode number of each controller mode."""

    name: str
    autopilot: int
    vehicle_type: int
    mode_numbers: dict[Mode, int]
    """Custom mode per controller mode; DISARMED is absent (a disarmed vehicle reports the
    flight mode it will arm into, as ArduPilot does)."""
    mode_names: dict[int, str]
    """What a ground station that knows (autopilot, type) calls each number (pymavlink's table)."""
    z_centre_500: bool
    """MANUAL_CONTROL.z as a throttle 0..1000 with 500 = neutral (QGC's ArduPilot plugins) instead
    of the message's own -1000..1000 with 0 = neutral."""

    def custom_mode(self, mode: Mode, selected: Mode) -> int:
        """The number to report for `mode`; a disarmed vehicle reports `selected`."""
        return self.mode_numbers[selected if mode is Mode.DISARMED else mode]

    def requested_mode(self, custom_mode: int) -> Mode | None:
        """The flight mode a ground station asks for with `custom_mode`, or None if it is not one
        a pilot may select (FAILSAFE's number, unknown numbers)."""
        for mode in FLIGHT_MODES:
            if self.mode_numbers[mode] == custom_mode:
                return mode
        return None

    def gcs_name(self, mode: Mode, selected: Mode) -> str:
        number = self.custom_mode(mode, selected)
        return self.mode_names.get(number, f"Mode({number})")


BLIMP = Identity(
    name="blimp",
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=MAV_TYPE_AIRSHIP,
    mode_numbers={Mode.FAILSAFE: 0, Mode.MANUAL: 1, Mode.CONTINUOUS: 2, Mode.ASSIST: 100,
                  Mode.ASSIST_RATE: 101, Mode.ASSIST_TURN: 102},
    mode_names={0: "LAND", 1: "MANUAL", 2: "VELOCITY", 3: "LOITER", 4: "RTL", 5: "AUTO",
                6: "HOLD"},
    z_centre_500=False,
)

COPTER = Identity(
    name="copter",
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=MAV_TYPE_QUADROTOR,
    mode_numbers={Mode.ASSIST_TURN: 0, Mode.MANUAL: 1, Mode.CONTINUOUS: 2, Mode.ASSIST_RATE: 5,
                  Mode.FAILSAFE: 9, Mode.ASSIST: 16},
    mode_names={0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
                6: "RTL", 9: "LAND", 16: "POSHOLD"},
    z_centre_500=True,
)

IDENTITIES = {i.name: i for i in (BLIMP, COPTER)}


def identity(name: str) -> Identity:
    try:
        return IDENTITIES[name]
    except KeyError:
        raise ValueError(f"identity {name!r}: use {' or '.join(IDENTITIES)}") from None
