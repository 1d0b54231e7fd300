"""The flight-mode table is the one source: every map of modes derives from it.

Each derivation (the wire enum, the law table, the pilot's selectable modes, the keyboard keys,
the joystick buttons, the maneuver tokens, the CLI's choices, the MAVLink numbers and names) is
checked row by row against the table, and a table with one more row (a mode file written here)
is shown to reach every derivation that takes a table: adding a mode is one file and one row.
"""

from __future__ import annotations

import dataclasses
import inspect
import pathlib
import sys

import pytest

from schemas.common import Mode
from schemas.flight_modes import FLIGHT_MODE_TABLE, check_table
from services.cli.common import flight_mode_names
from services.controller import law_table
from services.mavlink import modes as mavlink_modes
from services.pilot import joystick, keyboard, script
from services.pilot.inputs import PILOT_MODES

ROWS = {Mode(r.wire): r for r in FLIGHT_MODE_TABLE}
LIFECYCLE = ("enter", "configure", "demand", "exit")


def test_the_wire_enum_is_the_table():
    assert [(m.name, m.value) for m in Mode] == [(r.name, r.wire) for r in FLIGHT_MODE_TABLE]
    assert "disarmed" not in {m.value for m in Mode} and "failsafe" not in {m.value for m in Mode}


def test_the_law_table_is_the_table():
    assert {m: r.sections for m, r in ROWS.items()} == law_table.LAW_SECTIONS
    assert {m for m, r in ROWS.items() if r.selectable} == law_table.FLIGHT_MODES
    for row in ROWS.values():
        cls = law_table.law_class(row)
        assert cls.__module__ == f"services.controller.laws.{row.law}"
        for name in LIFECYCLE:
            assert callable(getattr(cls, name)), f"{row.law}.LAW lacks {name}"
        assert list(inspect.signature(cls.__init__).parameters) == [
            "self", "params", "mixer", "vehicle"]


def test_the_pilot_side_maps_are_the_table():
    selectable = [Mode(r.wire) for r in FLIGHT_MODE_TABLE if r.selectable]
    assert list(PILOT_MODES) == selectable
    assert {ROWS[m].keyboard_key: m for m in selectable} == keyboard._MODE_KEYS
    assert dict(joystick.MODE_BUTTONS) == {ROWS[m].joystick_button: m for m in selectable}
    for m in selectable:  # every row's button is a field of both layouts
        assert ROWS[m].joystick_button in joystick.JoystickLayout.model_fields
        assert ROWS[m].joystick_button in joystick.RawLayout.model_fields
    assert {ROWS[m].script_token: m for m in selectable} == script._MODE_NAMES
    assert flight_mode_names() == tuple(m.value for m in selectable)


@pytest.mark.parametrize("identity", [mavlink_modes.BLIMP, mavlink_modes.COPTER])
def test_the_mavlink_numbers_and_names_are_the_table(identity):
    copter = identity is mavlink_modes.COPTER
    for mode, row in ROWS.items():
        number = row.copter_number if copter else row.blimp_number
        name = row.copter_gcs_name if copter else row.blimp_gcs_name
        assert identity.mode_numbers[mode] == number
        assert identity.requested_mode(number) is (mode if row.selectable else None)
        assert identity.gcs_name(mode) == (name or f"Mode({number})")
    assert identity.requested_mode(identity.failsafe_number) is None
    assert identity.custom_mode(Mode.MANUAL, in_failsafe=True) == identity.failsafe_number


def test_a_duplicate_key_or_number_is_refused():
    first = FLIGHT_MODE_TABLE[0]
    with pytest.raises(ValueError, match="keyboard_key"):
        check_table((*FLIGHT_MODE_TABLE, dataclasses.replace(
            first, name="X", wire="x", law="x", blimp_number=90, copter_number=90,
            joystick_button="mode_x", script_token="x")))


NEW_MODE_PROGRAM = r'''
import importlib.util, pathlib, sys, types
# The table module alone, before the schemas package (whose enum is built from it) is imported.
path = pathlib.Path("schemas/flight_modes.py").resolve()
spec = importlib.util.spec_from_file_location("schemas.flight_modes", path)
table = importlib.util.module_from_spec(spec)
sys.modules["schemas.flight_modes"] = table
spec.loader.exec_module(table)
FlightModeRow = table.FlightModeRow

# One file: a mode module (here built in memory) with its LAW ...
SOURCE = """
from services.controller.laws import Demand
class HoverLaw:
    windowed = False
    release_tail_s = tail_fade_s = 0.0
    protect_window = False
    def __init__(self, params, mixer, vehicle):
        self.entered = 0
    def enter(self, entry):
        self.entered += 1
        return None
    def configure(self, params):
        pass
    def demand(self, ctx):
        return Demand(0.0, 0.0, ctx.fz_n, 0.001)
    def exit(self):
        pass
LAW = HoverLaw
"""
module = types.ModuleType("services.controller.laws.hover_test")
sys.modules[module.__name__] = module
# ... and one row, before anything derives from the table.
table.FLIGHT_MODE_TABLE = (*table.FLIGHT_MODE_TABLE, FlightModeRow(
    "HOVER_TEST", "hover_test", "hover_test", ("balancing",), True, 120, "HOVER", 21, "HOVER",
    "mode_hover_test", "9", "hover", "a test mode"))
exec(SOURCE, module.__dict__)

from schemas.common import Header, Mode
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller import law_table
from services.controller.core import HybridController
from services.controller.params import ControllerParams
from services.mavlink.modes import BLIMP, COPTER
from services.pilot import keyboard, script
from services.pilot.inputs import PILOT_MODES
from services.cli.common import flight_mode_names
from tests.controller.samples import imu

hover = Mode.HOVER_TEST
assert hover.value == "hover_test"
assert hover in law_table.FLIGHT_MODES and law_table.LAW_SECTIONS[hover] == ("balancing",)
assert hover in PILOT_MODES and keyboard._MODE_KEYS["9"] is hover
assert script._MODE_NAMES["hover"] is hover and "hover_test" in flight_mode_names()
assert BLIMP.requested_mode(120) is hover and BLIMP.gcs_name(hover) == "HOVER"
assert COPTER.requested_mode(21) is hover
c = HybridController(VehicleParams(), ControllerParams(), initial_mode=Mode.ASSIST)
h = Header(source="pilot", seq=0, stamp_s=0.0)
c.step(0.0, imu(0.0), PilotCommand(header=h, arm=True), 0.0)
s = c.step(0.01, imu(0.01), PilotCommand(header=h, arm=True, mode_request=hover), 0.0)
assert s.flight_mode is hover and s.motors_live and c.law(hover).entered == 1, s
assert abs(s.delivered_mz_n_m - 0.001) < 1e-9
print("new mode flies")
'''


@pytest.mark.timeout(60)
def test_adding_a_mode_is_one_file_and_one_row():
    """A fresh interpreter adds one mode file and one table row before anything is imported:
    the enum, the law table, the pilot's keys and tokens, the CLI's choices and the MAVLink
    numbers all have the new mode, and the controller switches into it and flies its law."""
    import subprocess

    root = pathlib.Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", NEW_MODE_PROGRAM], capture_output=True,
                         text=True, timeout=50, cwd=root)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "new mode flies" in out.stdout
