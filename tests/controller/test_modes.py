"""The vehicle state machine: arming, the flight mode and the failsafe cause, kept apart."""

from __future__ import annotations

import pytest

from schemas.common import ArmingState, FailsafeState, Header, Mode
from schemas.pilot import PilotCommand
from schemas.stop import StopAction
from services.controller.modes import ModeMachine

DISARMED, ARMED = ArmingState.DISARMED, ArmingState.ARMED


def cmd(**kw) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", seq=0, stamp_s=0.0), **kw)


NEUTRAL = cmd()
ARM = cmd(arm=True)


def armed_machine(mode: Mode = Mode.ASSIST) -> ModeMachine:
    m = ModeMachine(mode, pilot_timeout_s=0.5, failsafe_disarm_s=5.0)
    m.update(0.0, NEUTRAL, 0.0)
    s = m.update(0.01, ARM, 0.0)
    assert s.arming is ARMED and s.flight_mode is mode and s.motors_live
    return m


def test_starts_disarmed_and_stays_disarmed_without_arm():
    m = ModeMachine()
    for k in range(100):
        s = m.update(k * 0.01, cmd(surge_norm=0.5), 0.0)
        assert s.arming is DISARMED and not s.motors_live


def test_arm_button_goes_to_the_selected_flight_mode():
    m = ModeMachine(Mode.ASSIST)
    s = m.update(0.0, ARM, 0.0)
    assert s.arming is ARMED and s.flight_mode is Mode.ASSIST and s.changed and s.entered
    assert s.previous_flight_mode is None  # entered from neutral motors


def test_arming_needs_neutral_sticks_and_a_fresh_press():
    m = ModeMachine(Mode.ASSIST)
    assert m.update(0.0, cmd(arm=True, surge_norm=0.5), 0.0).arming is DISARMED
    # Centring the stick while still holding arm does not arm: the press was rejected.
    assert m.update(0.1, ARM, 0.0).arming is DISARMED
    m.update(0.2, NEUTRAL, 0.0)
    assert m.update(0.3, ARM, 0.0).arming is ARMED


def test_the_default_flight_mode_is_assist_turn():
    m = ModeMachine()
    assert m.update(0.0, ARM, 0.0).flight_mode is Mode.ASSIST_TURN


def test_arming_needs_a_fresh_command():
    m = ModeMachine(pilot_timeout_s=0.5)
    assert m.update(0.0, ARM, 0.6).arming is DISARMED
    assert m.update(0.0, None, None).arming is DISARMED


def test_arming_needs_the_imu():
    m = ModeMachine()
    s = m.update(0.0, ARM, 0.0, imu_ok=False)
    assert s.arming is DISARMED and s.failsafe is FailsafeState.IMU_LOST
    assert m.update(0.1, ARM, 0.0).arming is DISARMED  # the press was consumed


def test_a_mode_request_while_disarmed_selects_and_never_arms():
    m = ModeMachine(Mode.ASSIST)
    for k, mode in enumerate([Mode.MANUAL, Mode.CONTINUOUS, Mode.MANUAL]):
        s = m.update(k * 0.1, cmd(mode_request=mode), 0.0)
        assert s.arming is DISARMED and s.flight_mode is mode  # reported: the mode it arms into
    s = m.update(1.0, cmd(arm=True), 0.0)
    assert s.arming is ARMED and s.flight_mode is Mode.MANUAL


@pytest.mark.parametrize("target", list(Mode))
def test_mode_request_while_armed_switches(target):
    m = armed_machine(Mode.ASSIST if target is not Mode.ASSIST else Mode.MANUAL)
    previous = m.flight_mode
    s = m.update(0.1, cmd(mode_request=target), 0.0)
    assert s.flight_mode is target and s.changed and s.entered and s.arming is ARMED
    assert s.previous_flight_mode is previous


def test_a_refused_switch_keeps_the_previous_mode():
    m = armed_machine(Mode.ASSIST)
    m.update(0.1, cmd(mode_request=Mode.MANUAL), 0.0)
    m.refuse_switch(Mode.ASSIST)
    s = m.update(0.2, cmd(mode_request=None), 0.0)
    assert s.flight_mode is Mode.ASSIST and not s.entered


@pytest.mark.parametrize("how", [cmd(disarm=True), cmd(disarm=True, arm=True)])
def test_disarm_button(how):
    m = armed_machine()
    s = m.update(0.1, how, 0.0)
    assert s.arming is DISARMED and not s.motors_live and s.failsafe is FailsafeState.OK


def test_held_arm_button_does_not_rearm_after_disarm():
    m = armed_machine()
    m.update(0.1, cmd(arm=True, disarm=True), 0.0)
    assert m.update(0.2, ARM, 0.0).arming is DISARMED


def test_failsafe_is_armed_with_neutral_motors_and_recovers_on_centred_sticks():
    m = armed_machine(Mode.CONTINUOUS)
    assert m.update(0.5, cmd(surge_norm=0.4), 0.5).motors_live  # 0.5 s: still fresh
    s = m.update(0.51, cmd(surge_norm=0.4), 0.51)
    assert s.arming is ARMED and not s.motors_live and s.failsafe is FailsafeState.PILOT_LOST
    assert m.update(0.6, None, None).failsafe is FailsafeState.PILOT_LOST
    # The link returns with the stick still deflected: the failsafe holds (armed, neutral).
    s = m.update(1.0, cmd(surge_norm=0.4), 0.0)
    assert s.arming is ARMED and not s.motors_live
    s = m.update(1.1, NEUTRAL, 0.0)
    assert s.motors_live and s.flight_mode is Mode.CONTINUOUS and s.failsafe is FailsafeState.OK
    assert s.entered and s.previous_flight_mode is None  # entered afresh from neutral


def test_missing_pilot_is_failsafe():
    m = armed_machine()
    s = m.update(0.1, None, None)
    assert s.arming is ARMED and s.failsafe is FailsafeState.PILOT_LOST


def test_failsafe_disarms_after_its_time_and_then_only_an_arm_edge_arms():
    m = armed_machine()
    m.update(1.0, None, None)
    assert m.update(5.99, None, None).arming is ARMED
    s = m.update(6.0, None, None)
    assert s.arming is DISARMED and s.failsafe is FailsafeState.OK
    # Centred sticks after the disarm time no longer recover: a deliberate re-arm is needed,
    # and a mode command is not one.
    assert m.update(6.1, NEUTRAL, 0.0).arming is DISARMED
    assert m.update(6.2, cmd(mode_request=Mode.CONTINUOUS), 0.0).arming is DISARMED
    s = m.update(6.3, ARM, 0.0)
    assert s.arming is ARMED and s.flight_mode is Mode.CONTINUOUS


def test_recovery_comes_too_late_when_the_disarm_time_passed_at_the_same_update():
    m = armed_machine()
    m.update(1.0, None, None)
    assert m.update(6.5, NEUTRAL, 0.0).arming is DISARMED


def test_a_mode_command_in_failsafe_selects_the_mode_to_resume_but_does_not_recover_deflected():
    m = armed_machine(Mode.ASSIST)
    m.update(1.0, None, None)
    s = m.update(1.1, cmd(mode_request=Mode.MANUAL, surge_norm=0.5), 0.0)
    assert s.arming is ARMED and not s.motors_live and s.flight_mode is Mode.MANUAL


def test_imu_loss_is_a_failsafe_while_armed():
    m = armed_machine()
    s = m.update(0.1, NEUTRAL, 0.0, imu_ok=False)
    assert s.arming is ARMED and s.failsafe is FailsafeState.IMU_LOST and not s.motors_live
    assert not m.update(0.2, NEUTRAL, 0.0, imu_ok=False).motors_live
    assert m.update(0.3, NEUTRAL, 0.0).motors_live  # IMU back, sticks centred


@pytest.mark.parametrize("action", list(StopAction))
def test_a_stop_disarms_at_once_from_any_state(action):
    for prepare in (lambda m: None, lambda m: m.update(0.1, None, None)):
        m = armed_machine()
        prepare(m)
        m.stop(action)
        assert m.arming is DISARMED and not m.motors_live
        s = m.update(0.2, cmd(surge_norm=0.5), 0.0)
        assert s.arming is DISARMED
        m.update(0.3, NEUTRAL, 0.0)
        rearmed = m.update(0.4, ARM, 0.0).arming is ARMED
        assert rearmed is (action is StopAction.DISARM)  # terminate latches


def _of(session: str, **kw) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", session=session, seq=0, stamp_s=0.0), **kw)


def test_an_arm_button_held_through_a_stop_stays_held_between_another_stations_commands():
    # Pilot A holds its arm button; a stop from elsewhere disarms. While nobody holds the
    # vehicle, pilot B's commands (button released) interleave with A's: A's held button is
    # still no press, so the stop stays; A releasing and pressing again arms.
    a, b = "a" * 16, "b" * 16
    m = ModeMachine(Mode.MANUAL, pilot_timeout_s=0.5, failsafe_disarm_s=5.0)
    m.update(0.0, _of(a), 0.0)
    assert m.update(0.01, _of(a, arm=True), 0.0).arming is ARMED
    m.stop(StopAction.DISARM)
    t = 0.02
    for _ in range(10):
        for command in (_of(b), _of(a, arm=True)):
            t += 0.01
            assert m.update(t, command, 0.0).arming is DISARMED
    m.update(t + 0.01, _of(a), 0.0)
    assert m.update(t + 0.02, _of(a, arm=True), 0.0).arming is ARMED


def test_the_arm_memory_is_bounded_and_a_forgotten_pilot_presses_anew():
    from services.controller.modes import ARM_MEMORY_SESSIONS

    m = ModeMachine(Mode.MANUAL, pilot_timeout_s=0.5, failsafe_disarm_s=5.0)
    m.update(0.0, _of("0" * 16, arm=True, surge_norm=0.5), 0.0)  # deflected: no arm
    for k in range(1, ARM_MEMORY_SESSIONS + 1):
        m.update(0.01 * k, _of(f"{k:016x}"), 0.0)
    assert m.update(1.0, _of("0" * 16, arm=True), 0.0).arming is ARMED


def test_an_internal_fault_is_a_failsafe_with_its_own_cause():
    m = armed_machine()
    m.internal_fault()
    s = m.update(0.1, cmd(surge_norm=0.3), 0.0)
    assert s.arming is ARMED and s.failsafe is FailsafeState.INTERNAL and not s.motors_live
    assert m.update(0.2, NEUTRAL, 0.0).motors_live


def test_failsafe_timer_survives_a_new_time_base():
    m = armed_machine()
    m.update(1.0, None, None)
    m.update(3.0, None, None)
    m.reset_time_base()
    m.update(0.0, None, None)  # the stamps restart: no jump counted
    assert m.update(2.9, None, None).arming is ARMED
    assert m.update(3.0, None, None).arming is DISARMED


def test_invalid_initial_mode():
    with pytest.raises(ValueError):
        ModeMachine("failsafe")  # type: ignore[arg-type]
