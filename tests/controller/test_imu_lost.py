"""IMU loss as a failsafe like pilot loss: the mode machine and the controller's pure API.

The service's watchdog calls `HybridController.imu_lost` while no valid IMU sample arrives and
`reset_time_base` when the IMU's clock restarts; these tests drive that API with explicit times.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas.common import FailsafeState, Header, Mode, WindowPhase
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.modes import ModeMachine
from services.controller.params import ControllerParams
from tests.controller.samples import imu
from tests.helpers.vehicle_state import disarmed, in_failsafe
from tests.helpers.vehicle_state import flying as is_flying

V = VehicleParams()
DT = 0.01
NEUTRAL6 = (0.0,) * 6
FLIGHT = [Mode.MANUAL, Mode.ASSIST, Mode.ASSIST_RATE, Mode.CONTINUOUS]


def pilot(**kw) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", seq=0, stamp_s=0.0), arm=True, **kw)


def flying(mode: Mode, t_end: float = 1.0, **sticks) -> HybridController:
    c = HybridController(V, ControllerParams(), initial_mode=mode)
    assert c.step(0.0, imu(0.0), pilot(), 0.0).armed
    k = 1
    while k * DT < t_end - 1e-9:
        s = c.step(k * DT, imu(k * DT, gyro=(0.0, 0.05, 0.1)), pilot(**sticks), 0.0)
        assert s.armed
        k += 1
    return c


# --- the mode machine -------------------------------------------------------------------------


def armed_machine(mode: Mode = Mode.ASSIST) -> ModeMachine:
    m = ModeMachine(mode, pilot_timeout_s=0.5, failsafe_disarm_s=5.0)
    assert is_flying(m.update(0.0, pilot(), 0.0), mode)
    return m


@pytest.mark.parametrize("mode", FLIGHT)
def test_imu_loss_is_failsafe_and_recovers_only_through_centred_sticks(mode):
    m = armed_machine(mode)
    s = m.update(0.1, pilot(surge_norm=0.5), 0.0, imu_ok=False)
    assert in_failsafe(s) and s.failsafe is FailsafeState.IMU_LOST
    # Centred sticks do not resume while the IMU is still missing.
    s = m.update(0.2, pilot(), 0.0, imu_ok=False)
    assert in_failsafe(s) and s.failsafe is FailsafeState.IMU_LOST
    # The IMU returns with a stick deflected: still FAILSAFE, still naming its cause.
    s = m.update(0.3, pilot(surge_norm=0.5), 0.0)
    assert in_failsafe(s) and s.failsafe is FailsafeState.IMU_LOST
    s = m.update(0.4, pilot(), 0.0)
    assert is_flying(s, mode) and s.armed and s.failsafe is FailsafeState.OK and s.changed


def test_imu_loss_disarms_after_failsafe_disarm_s_even_with_the_pilot_present():
    m = armed_machine()
    m.update(1.0, pilot(yaw_norm=1.0), 0.0, imu_ok=False)
    assert in_failsafe(m.update(5.99, pilot(yaw_norm=1.0), 0.0, imu_ok=False))
    assert disarmed(m.update(6.0, pilot(yaw_norm=1.0), 0.0, imu_ok=False))
    # Back after the disarm: a deliberate re-arm is needed, and the IMU must be present.
    s = m.update(6.1, pilot(), 0.0)
    assert disarmed(s) and s.failsafe is FailsafeState.OK


def test_arming_is_refused_while_the_imu_is_lost_and_the_press_is_consumed():
    m = ModeMachine(Mode.ASSIST)
    s = m.update(0.0, pilot(), 0.0, imu_ok=False)
    assert disarmed(s) and s.failsafe is FailsafeState.IMU_LOST
    # The button still held when the IMU returns does not arm by itself.
    assert disarmed(m.update(0.1, pilot(), 0.0))
    m.update(0.2, PilotCommand(header=Header(source="pilot", seq=0, stamp_s=0.0)), 0.0)
    assert is_flying(m.update(0.3, pilot(), 0.0), Mode.ASSIST)


def test_pilot_and_imu_lost_together_report_the_imu_then_the_pilot():
    m = armed_machine()
    s = m.update(0.1, None, None, imu_ok=False)
    assert in_failsafe(s) and s.failsafe is FailsafeState.IMU_LOST
    s = m.update(0.2, None, None)  # the IMU is back, the pilot is not
    assert in_failsafe(s) and s.failsafe is FailsafeState.PILOT_LOST
    assert is_flying(m.update(0.3, pilot(), 0.0), Mode.ASSIST)


def test_a_mode_request_in_imu_failsafe_selects_the_mode_resumed():
    m = armed_machine(Mode.ASSIST)
    m.update(0.1, pilot(), 0.0, imu_ok=False)
    assert in_failsafe(m.update(0.2, pilot(mode_request=Mode.MANUAL), 0.0, imu_ok=False))
    assert is_flying(m.update(0.3, pilot(), 0.0), Mode.MANUAL)


def test_disarm_button_works_while_the_imu_is_lost():
    m = armed_machine()
    m.update(0.1, pilot(), 0.0, imu_ok=False)
    assert disarmed(m.update(0.2, pilot(disarm=True), 0.0, imu_ok=False))


def test_failsafe_timer_survives_a_new_time_base():
    m = armed_machine()
    m.update(100.0, None, None, imu_ok=False)  # FAILSAFE at t = 100 on the old clock
    m.update(103.0, None, None, imu_ok=False)  # 3 s of it
    m.reset_time_base()
    assert in_failsafe(m.update(0.0, None, None))  # the jump back counts nothing
    assert in_failsafe(m.update(1.99, None, None))  # 4.99 s in all
    assert disarmed(m.update(2.0, None, None))  # 5 s in all


def test_a_clock_going_backwards_neither_freezes_nor_extends_the_timer():
    m = armed_machine()
    m.update(50.0, None, None)
    m.update(52.0, None, None)
    assert in_failsafe(m.update(10.0, None, None))  # backwards: +0
    assert in_failsafe(m.update(12.99, None, None))  # 4.99 s
    assert disarmed(m.update(13.0, None, None))


# --- the controller's API ---------------------------------------------------------------------


@pytest.mark.parametrize("mode", FLIGHT)
def test_imu_lost_holds_neutral_and_reports_until_centred_sticks(mode):
    c = flying(mode, surge_norm=0.6, yaw_norm=0.8)
    for k in range(30):  # 3 s of watchdog calls at 10 Hz, stick deflected throughout
        s = c.imu_lost(1.0 + 0.1 * k, pilot(surge_norm=0.6, yaw_norm=0.8), 0.0)
        assert in_failsafe(s) and s.throttle_norm == NEUTRAL6
        assert s.failsafe is FailsafeState.IMU_LOST and s.window_phase is WindowPhase.IDLE
    # The IMU returns, the stick is still deflected: motors stay neutral (no lurch).
    t = 4.0
    for _ in range(20):
        s = c.step(t, imu(t), pilot(surge_norm=0.6, yaw_norm=0.8), 0.0)
        assert s.throttle_norm == NEUTRAL6 and in_failsafe(s)
        t += DT
    s = c.step(t, imu(t), pilot(), 0.0)
    assert s.armed and is_flying(s, mode) and s.failsafe is FailsafeState.OK
    s = c.step(t + DT, imu(t + DT), pilot(surge_norm=0.6), 0.0)
    assert s.armed and s.throttle_norm[0] > 0.0


def test_imu_lost_longer_than_failsafe_disarm_s_disarms():
    c = flying(Mode.ASSIST, surge_norm=1.0)
    t = 1.0
    for _ in range(80):  # 8 s without IMU (the case): disarmed after 5 s
        s = c.imu_lost(t, pilot(surge_norm=1.0), 0.0)
        t += 0.1
    assert disarmed(s) and s.failsafe is FailsafeState.IMU_LOST
    s = c.step(t, imu(t), pilot(surge_norm=1.0), 0.0)
    assert not s.armed and s.throttle_norm == NEUTRAL6 and s.failsafe is FailsafeState.OK
    assert not c.step(t + DT, imu(t + DT), pilot(), 0.0).armed  # a new press is needed


@pytest.mark.parametrize("mode", FLIGHT)
def test_the_first_step_after_imu_loss_integrates_nothing(mode):
    c = flying(mode, surge_norm=0.5)
    c.imu_lost(1.0, pilot(), 0.0)
    c.imu_lost(1.3, pilot(), 0.0)
    # The IMU is back 0.5 s later with a tilted attitude: the filter re-seeds on it instead
    # of integrating the stale state over the gap.
    s = c.step(1.5, imu(1.5, pitch_rad=0.2), pilot(), 0.0)
    assert s.armed and s.dt_s == 0.0
    assert s.pitch_rad == pytest.approx(0.2, abs=1e-9)
    s = c.step(1.51, imu(1.51, pitch_rad=0.2), pilot(), 0.0)
    assert s.dt_s == pytest.approx(0.01)


def test_a_step_after_recovery_matches_a_fresh_controller():
    """After IMU loss nothing of the old flight's state is left: same outputs as a new one."""
    old = flying(Mode.CONTINUOUS, surge_norm=0.8, yaw_norm=1.0)  # integrators wound up
    old.imu_lost(1.0, pilot(), 0.0)
    new = HybridController(V, ControllerParams(), initial_mode=Mode.CONTINUOUS)
    new.step(1.4, imu(1.4, pitch_rad=0.1), pilot(), 0.0)
    old.step(1.4, imu(1.4, pitch_rad=0.1), pilot(), 0.0)
    for k in range(1, 40):
        t = 1.4 + k * DT
        sample = imu(t, gyro=(0.0, 0.02, 0.05), pitch_rad=0.1)
        cmd = pilot(surge_norm=0.4, yaw_norm=0.3)
        a, b = old.step(t, sample, cmd, 0.0), new.step(t, sample, cmd, 0.0)
        assert a.throttle_norm == b.throttle_norm, k


def test_reset_time_base_steps_the_new_clock_from_zero():
    c = flying(Mode.ASSIST, t_end=1.0, surge_norm=0.5)
    c.reset_time_base()
    s = c.step(0.0, imu(0.0, pitch_rad=0.1), pilot(surge_norm=0.5), 0.0)
    assert s.armed and s.dt_s == 0.0 and s.pitch_rad == pytest.approx(0.1, abs=1e-9)
    phases = []
    for k in range(1, 25):
        s = c.step(k * DT, imu(k * DT, pitch_rad=0.1), pilot(surge_norm=0.5), 0.0)
        assert s.dt_s == pytest.approx(DT)
        phases.append(s.window_phase)
    # The windows run on the new clock (not frozen at the old clock's 1.0 s).
    assert WindowPhase.BALANCING in phases and WindowPhase.STABILISING in phases


def test_an_undeclared_gap_longer_than_max_step_dt_integrates_nothing():
    c = flying(Mode.CONTINUOUS, surge_norm=0.5)
    gap = c.params.max_step_dt_s + 0.05
    s = c.step(1.0 + gap, imu(1.0 + gap, pitch_rad=-0.2), pilot(surge_norm=0.5), 0.0)
    assert s.armed and s.dt_s == 0.0 and s.pitch_rad == pytest.approx(-0.2, abs=1e-9)
    s = c.step(1.0 + gap + DT, imu(1.0 + gap + DT), pilot(surge_norm=0.5), 0.0)
    assert s.dt_s == pytest.approx(DT)


@settings(max_examples=60, deadline=None)
@given(
    mode=st.sampled_from(FLIGHT),
    sticks=st.tuples(*(st.floats(-1.0, 1.0) for _ in range(4))),
    arm=st.booleans(),
    age=st.one_of(st.none(), st.floats(0.0, 10.0)),
    n=st.integers(1, 40),
)
def test_no_motor_turns_while_the_imu_is_lost(mode, sticks, arm, age, n):
    c = flying(mode, t_end=0.3, surge_norm=0.5)
    cmd = PilotCommand(
        header=Header(source="pilot", seq=0, stamp_s=0.0),
        surge_norm=sticks[0],
        sway_norm=sticks[1],
        heave_norm=sticks[2],
        yaw_norm=sticks[3],
        arm=arm,
    )
    for k in range(n):
        s = c.imu_lost(0.3 + 0.1 * k, cmd, age)
        assert not s.motors_live and s.throttle_norm == NEUTRAL6
        assert s.failsafe is FailsafeState.IMU_LOST
