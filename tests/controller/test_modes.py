"""The mode state machine: arming, disarming, mode requests and the pilot-lost failsafe."""

from __future__ import annotations

import pytest

from schemas.common import FailsafeState, Header, Mode
from schemas.pilot import PilotCommand
from services.controller.modes import ModeMachine


def cmd(**kw) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", seq=0, stamp_s=0.0), **kw)


NEUTRAL = cmd()
ARM = cmd(arm=True)


def armed_machine(mode: Mode = Mode.ASSIST) -> ModeMachine:
    m = ModeMachine(mode, pilot_timeout_s=0.5, failsafe_disarm_s=5.0)
    m.update(0.0, NEUTRAL, 0.0)
    assert m.update(0.01, ARM, 0.0).mode is mode
    return m


def test_starts_disarmed_and_stays_disarmed_without_arm():
    m = ModeMachine()
    for k in range(100):
        s = m.update(k * 0.01, cmd(surge_norm=0.5), 0.0)
        assert s.mode is Mode.DISARMED and not s.armed


def test_arm_button_goes_to_the_selected_flight_mode():
    m = ModeMachine(Mode.ASSIST)
    s = m.update(0.0, ARM, 0.0)
    assert s.mode is Mode.ASSIST and s.armed and s.changed


def test_arming_needs_neutral_sticks_and_a_fresh_press():
    m = ModeMachine(Mode.ASSIST)
    assert m.update(0.0, cmd(arm=True, surge_norm=0.5), 0.0).mode is Mode.DISARMED
    # Centring the stick while still holding arm does not arm: the press was rejected.
    assert m.update(0.1, ARM, 0.0).mode is Mode.DISARMED
    m.update(0.2, NEUTRAL, 0.0)
    assert m.update(0.3, ARM, 0.0).mode is Mode.ASSIST


def test_the_default_flight_mode_is_assist_turn():
    m = ModeMachine()
    assert m.update(0.0, ARM, 0.0).mode is Mode.ASSIST_TURN


def test_arming_needs_a_fresh_command():
    m = ModeMachine(pilot_timeout_s=0.5)
    assert m.update(0.0, ARM, 0.6).mode is Mode.DISARMED
    assert m.update(0.0, None, None).mode is Mode.DISARMED


def test_mode_request_while_disarmed_selects_the_mode_armed_into():
    m = ModeMachine(Mode.ASSIST)
    assert m.update(0.0, cmd(mode_request=Mode.MANUAL), 0.0).mode is Mode.DISARMED
    assert m.update(0.1, cmd(arm=True), 0.0).mode is Mode.MANUAL


@pytest.mark.parametrize(
    "target", [Mode.MANUAL, Mode.CONTINUOUS, Mode.ASSIST, Mode.ASSIST_RATE, Mode.ASSIST_TURN]
)
def test_mode_request_while_armed_switches(target):
    m = armed_machine(Mode.ASSIST if target is not Mode.ASSIST else Mode.MANUAL)
    s = m.update(0.1, cmd(mode_request=target), 0.0)
    assert s.mode is target and s.changed


def test_failsafe_cannot_be_requested():
    m = armed_machine()
    assert m.update(0.1, cmd(mode_request=Mode.FAILSAFE), 0.0).mode is Mode.ASSIST


@pytest.mark.parametrize(
    "how", [cmd(disarm=True), cmd(disarm=True, arm=True), cmd(mode_request=Mode.DISARMED)]
)
def test_disarm_from_any_mode(how):
    m = armed_machine()
    s = m.update(0.1, how, 0.0)
    assert s.mode is Mode.DISARMED and not s.armed


def test_held_arm_button_does_not_rearm_after_disarm():
    m = armed_machine()
    m.update(0.1, cmd(arm=True, disarm=True), 0.0)
    assert m.update(0.2, ARM, 0.0).mode is Mode.DISARMED


def test_pilot_timeout_goes_failsafe_then_resumes_on_neutral_sticks():
    m = armed_machine(Mode.CONTINUOUS)
    assert m.update(0.5, cmd(surge_norm=0.4), 0.5).mode is Mode.CONTINUOUS  # 0.5 s: still fresh
    s = m.update(0.51, cmd(surge_norm=0.4), 0.51)
    assert s.mode is Mode.FAILSAFE and not s.armed and s.failsafe is FailsafeState.PILOT_LOST
    assert m.update(0.6, None, None).mode is Mode.FAILSAFE
    # The link returns with the stick still deflected: stay in failsafe.
    assert m.update(1.0, cmd(surge_norm=0.4), 0.0).mode is Mode.FAILSAFE
    s = m.update(1.1, NEUTRAL, 0.0)
    assert s.mode is Mode.CONTINUOUS and s.armed and s.failsafe is FailsafeState.OK


def test_missing_pilot_is_failsafe():
    m = armed_machine()
    assert m.update(0.1, None, None).mode is Mode.FAILSAFE


def test_long_failsafe_disarms():
    m = armed_machine()
    m.update(1.0, None, None)
    assert m.update(5.99, None, None).mode is Mode.FAILSAFE
    assert m.update(6.0, None, None).mode is Mode.DISARMED
    assert m.update(6.1, NEUTRAL, 0.0).mode is Mode.DISARMED  # needs a deliberate re-arm
    assert m.update(6.2, ARM, 0.0).mode is Mode.ASSIST


def test_invalid_initial_mode():
    with pytest.raises(ValueError):
        ModeMachine(Mode.FAILSAFE)
