"""Which mode file flies which flight mode, read from the flight-mode table.

`FLIGHT_MODES` (the selectable ones), `LAW_SECTIONS` (the parameter sections each mode is
configured from) and `build_law` are derived from `schemas.flight_modes.FLIGHT_MODE_TABLE`;
nothing here names a mode. Adding a flight mode is a file in services/controller/laws/ (with
its `LAW`) and a row in the table.
"""

from __future__ import annotations

import importlib

from schemas.common import Mode
from schemas.flight_modes import DEFAULT_FLIGHT_MODE_WIRE, FLIGHT_MODE_TABLE, FlightModeRow
from services.common.vehicle import VehicleParams
from services.controller.laws import FlightMode
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams

ROWS: dict[Mode, FlightModeRow] = {Mode(row.wire): row for row in FLIGHT_MODE_TABLE}
FLIGHT_MODES: frozenset[Mode] = frozenset(m for m, row in ROWS.items() if row.selectable)
"""The flight modes a pilot or a ground station may select."""
DEFAULT_FLIGHT_MODE = Mode(DEFAULT_FLIGHT_MODE_WIRE)
LAW_SECTIONS: dict[Mode, tuple[str, ...]] = {m: row.sections for m, row in ROWS.items()}
"""The parameter sections each mode is configured from (a live set re-configures it)."""


def law_class(row: FlightModeRow) -> type[FlightMode]:
    """The `LAW` of the row's file in services/controller/laws/."""
    module = importlib.import_module(f"services.controller.laws.{row.law}")
    return module.LAW  # type: ignore[no-any-return]


def build_law(mode: Mode, p: ControllerParams, mixer: Mixer, vehicle: VehicleParams
              ) -> FlightMode:
    """The flight mode object of `mode`, configured from the parameters."""
    row = ROWS.get(mode)
    if row is None:
        raise ValueError(f"{mode} is not a flight mode")
    return law_class(row)(p, mixer, vehicle)
