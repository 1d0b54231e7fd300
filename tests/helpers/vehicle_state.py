"""Reading the vehicle state (arming, flight mode, failsafe) in tests, for any object that has
`arming`/`armed`, `flight_mode`, `failsafe` and `motors_live` (ModeState, ControllerStep,
ControllerStatus)."""

from __future__ import annotations

from typing import Any

from schemas.common import FailsafeState, Mode


def flying(s: Any, mode: Mode | None = None) -> bool:
    """Armed, no failsafe (the flight law flies), in `mode` if given."""
    return bool(s.motors_live) and (mode is None or s.flight_mode is mode)


def in_failsafe(s: Any) -> bool:
    """Armed with a failsafe cause: the motors are held neutral."""
    return bool(s.armed) and s.failsafe is not FailsafeState.OK


def disarmed(s: Any) -> bool:
    return not s.armed


def label(s: Any) -> str:
    """One word for logs and messages: disarmed, failsafe:<cause> or the flight mode."""
    if not s.armed:
        return "disarmed"
    if s.failsafe is not FailsafeState.OK:
        return f"failsafe:{s.failsafe.value}"
    return s.flight_mode.value
