"""Colours of the dashboard (0xRRGGBBAA): state lanes, axes, motors, vehicles, IMU vs truth.

IMU and truth curves of one quantity never share a colour: truth is the saturated axis colour,
the IMU estimate a lighter tint of the same hue, so the pair reads as one axis and two sources.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from schemas.common import FailsafeState, Mode, WindowPhase
from schemas.health import ServiceState

WINDOW_PHASE_COLORS: dict[str, int] = {
    WindowPhase.IDLE.value: 0x9E9E9EFF,
    WindowPhase.BALANCING.value: 0xFFA726FF,
    WindowPhase.STABILISING.value: 0x42A5F5FF,
}
_MODE_PALETTE = (0xAB47BCFF, 0x66BB6AFF, 0x9CCC65FF, 0x26A69AFF, 0x5C6BC0FF, 0xD4E157FF)
MODE_COLORS: dict[str, int] = {}
for _i, _mode in enumerate(Mode):
    MODE_COLORS[_mode.value] = _MODE_PALETTE[_i % len(_MODE_PALETTE)]  # new modes get a colour
_FAILSAFE_PALETTE = (0xFFA726FF, 0xEF5350FF, 0xFF7043FF, 0xEC407AFF)
FAILSAFE_COLORS: dict[str, int] = {FailsafeState.OK.value: 0x66BB6AFF}
if hasattr(FailsafeState, "SHUTDOWN"):
    FAILSAFE_COLORS[FailsafeState.SHUTDOWN.value] = 0x757575FF
for _i, _state in enumerate(s for s in FailsafeState if s.value not in FAILSAFE_COLORS):
    FAILSAFE_COLORS[_state.value] = _FAILSAFE_PALETTE[_i % len(_FAILSAFE_PALETTE)]
ARMED_COLORS: dict[str, int] = {"armed": 0xEF5350FF, "disarmed": 0x757575FF}
SERVICE_STATE_COLORS: dict[str, int] = {
    ServiceState.STARTING.value: 0x42A5F5FF,
    ServiceState.RUNNING.value: 0x66BB6AFF,
    ServiceState.DEGRADED.value: 0xFFA726FF,
    ServiceState.STOPPING.value: 0x757575FF,
}
ENUM_COLORS: dict[str, dict[str, int]] = {
    "window_phase": WINDOW_PHASE_COLORS, "flight_mode": MODE_COLORS, "failsafe": FAILSAFE_COLORS,
    "arming": ARMED_COLORS,
}
"""State-lane colours by ControllerStatus field name."""

AXIS_COLORS = (0xE53935FF, 0x43A047FF, 0x1E88E5FF)
"""x/roll red, y/pitch green, z/yaw blue: ground truth and commands."""
IMU_AXIS_COLORS = (0xFF8A80FF, 0xB9F6CAFF, 0x82B1FFFF)
"""The same hues, light: the IMU's estimate of the same axis."""
MOTOR_COLORS = (0xE53935FF, 0xFB8C00FF, 0xFDD835FF, 0x43A047FF, 0x1E88E5FF, 0x8E24AAFF)
VEHICLE_COLORS = (0x26C6DAFF, 0xFF7043FF, 0x9CCC65FF, 0xAB47BCFF, 0xFFCA28FF, 0x5C6BC0FF)
STATUS_COLORS = (0xFFD600FF, 0x00E5FFFF, 0xFF4081FF, 0x76FF03FF, 0xFF9100FF, 0xD500F9FF)
"""Cycled over the controller's numeric fields."""


def rgba(colors: Iterable[int]) -> np.ndarray:
    """0xRRGGBBAA integers as the unambiguous uint32 array Rerun wants."""
    return np.asarray(list(colors), dtype=np.uint32)
