"""HybridController.step: modes, windows and mixing wired together, with explicit sample times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas.common import ArmingState, FailsafeState, Header, Mode, WindowPhase
from schemas.controller import ControllerStatus
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.modes import FLIGHT_MODES
from services.controller.params import ControllerParams, apply_param_update
from services.controller.presets import preset_values
from services.controller.step import STATUS_FIELDS, ControllerStep
from tests.controller.samples import imu

V = VehicleParams()
DT = 0.01
B, S, ID = WindowPhase.BALANCING, WindowPhase.STABILISING, WindowPhase.IDLE


def pilot(t: float = 0.0, **kw) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", seq=0, stamp_s=t), **kw)


def with_params(values: dict) -> ControllerParams:
    return apply_param_update(ControllerParams(), values)


def integral(c: HybridController) -> float:
    return c.law(Mode.ASSIST).integrators()["pitch"]


def armed(mode: Mode = Mode.ASSIST, params: ControllerParams | None = None) -> HybridController:
    c = HybridController(V, params or ControllerParams(), initial_mode=mode)
    step = c.step(0.0, imu(0.0), pilot(arm=True), 0.0)
    assert step.motors_live and step.flight_mode is mode
    return c


def fly(c: HybridController, t0: float, n: int, gyro=(0.0, 0.0, 0.0), **sticks
        ) -> list[ControllerStep]:
    """n steps from t0 at DT with the sticks held and the IMU measuring `gyro` (rad/s)."""
    return [c.step(t0 + k * DT, imu(t0 + k * DT, gyro=gyro), pilot(arm=True, **sticks), 0.0)
            for k in range(n)]


def test_no_motor_turns_before_arming():
    c = HybridController(V, ControllerParams())
    for k in range(50):
        s = c.step(k * DT, imu(k * DT, gyro=(0, 0, 0.3)), pilot(surge_norm=1.0, yaw_norm=1.0), 0.0)
        assert not s.armed and s.throttle_norm == (0.0,) * 6 and s.arming is ArmingState.DISARMED


def test_status_fields_build_a_valid_controller_status():
    c = armed()
    steps = fly(c, 0.01, 30, surge_norm=0.5, yaw_norm=-0.3, heave_norm=0.2)
    steps.append(c.step(0.5, imu(0.5), None, None))  # failsafe
    for s in steps:
        fields = s.status_fields()
        assert set(fields) == set(STATUS_FIELDS)
        status = ControllerStatus(
            header=Header(source="controller", seq=0, stamp_s=0.0),
            **fields,
            throttle_norm=s.throttle_norm,
            pilot_age_s=0.0,
        )
        assert (status.flight_mode, status.arming, status.failsafe) == (
            s.flight_mode, s.arming, s.failsafe)
    assert set(STATUS_FIELDS) | {"header", "throttle_norm", "pilot_age_s", "step_latency_s",
                                 "pilot_session"} == set(
        ControllerStatus.model_fields
    )


def test_manual_mixes_sticks_straight_at_full_authority():
    c = armed(Mode.MANUAL)
    s = fly(c, 0.01, 1, surge_norm=1.0)[0]
    assert s.throttle_norm[:4] == pytest.approx((1.0, 1.0, 0.0, 0.0))
    assert s.window_phase is ID and s.stabiliser_torque_n_m == 0.0
    s = fly(c, 0.02, 1, yaw_norm=1.0)[0]
    assert s.throttle_norm[:4] == pytest.approx((0.0, 1.0, 0.0, 1.0))  # 1 + 3: +yaw couple
    s = fly(c, 0.03, 1, heave_norm=1.0)[0]
    assert s.throttle_norm[4:] == pytest.approx((1.0, 1.0))


def test_assist_window_phases_at_100_hz():
    c = armed()
    fly(c, 0.01, 99)  # the arming window has long ended
    steps = fly(c, 1.0, 30, surge_norm=0.5) + fly(c, 1.3, 30)
    phases = [s.window_phase for s in steps]
    # The paper: one window per event, then the stick alone although it is still held.
    assert phases[:30] == [B] * 10 + [S] * 10 + [ID] * 10
    # Release at 1.30 is an event: a window from 1.30 to 1.50, then idle.
    assert phases[30:] == [B] * 10 + [S] * 10 + [ID] * 10
    assert steps[0].command_event and steps[0].command_surge_norm == 0.5
    assert steps[30].command_event and steps[30].command_surge_norm == 0.0
    assert steps[-1].throttle_norm == (0.0,) * 6


def test_preemption_restarts_the_window_at_the_event():
    c = armed()
    fly(c, 0.01, 99)
    a = fly(c, 1.0, 15, surge_norm=0.5)
    b = fly(c, 1.15, 25, surge_norm=0.5, yaw_norm=0.5)
    assert a[-1].window_phase is S
    assert b[0].command_event and b[0].window_phase is B and b[0].time_in_window_s == 0.0
    assert [s.window_phase for s in b[:20]] == [B] * 10 + [S] * 10


def test_yaw_stick_is_applied_in_balancing_and_ignored_by_the_stabiliser():
    c = armed()
    fly(c, 0.01, 99)
    steps = fly(c, 1.0, 20, yaw_norm=1.0)
    assert all(s.delivered_mz_n_m == pytest.approx(c.mixer.mz_max_n_m) for s in steps[:10])
    # No rotation measured, no lag pending -> the stabiliser pushes only on the anticipated
    # rate (the +yaw torque still in the motors): it opposes it and never follows the stick.
    assert all(s.delivered_mz_n_m <= 0.0 for s in steps[10:])


def test_stabiliser_acts_only_in_the_stabilising_phase():
    c = armed()
    fly(c, 0.01, 99)
    steps = fly(c, 1.0, 40, gyro=(0.0, 0.0, 0.2), surge_norm=0.3)
    for s in steps:
        if s.window_phase is S:
            assert s.stabiliser_torque_n_m < 0.0 and s.stabiliser_active
        else:
            assert s.stabiliser_torque_n_m == 0.0 and not s.stabiliser_active
    assert steps[15].stabiliser_u_n_m == pytest.approx(
        c.mixer.yaw_authority_n_m(steps[15].demand_fx_n, 0)
    )


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from([-1.0, -0.3, 0.0, 0.2, 1.0]), st.integers(1, 40)),
        min_size=1,
        max_size=8,
    ),
    st.integers(0, 2**31 - 1),
)
def test_stabiliser_never_active_outside_the_stabilising_phase(segments, seed):
    rng = np.random.default_rng(seed)
    c = armed()
    t = 0.0
    for value, n in segments:
        for _ in range(n):
            t += DT
            g = tuple(rng.normal(0, 0.1, 3))
            axis = int(rng.integers(0, 4))
            sticks = dict.fromkeys(("surge_norm", "sway_norm", "heave_norm", "yaw_norm"), 0.0)
            sticks[list(sticks)[axis]] = value
            s = c.step(t, imu(t, gyro=g), pilot(arm=True, **sticks), 0.0)
            if s.window_phase is not S:
                assert s.stabiliser_torque_n_m == 0.0 and not s.stabiliser_active


def test_heave_drives_the_verticals_in_every_phase():
    c = armed()
    steps = fly(c, 0.01, 99) + fly(c, 1.0, 20, heave_norm=0.5, surge_norm=0.3)
    steps += fly(c, 1.2, 1, heave_norm=0.5)  # any phase
    for s in steps[99:]:
        assert s.throttle_norm[4] == pytest.approx(0.5) and s.throttle_norm[5] == pytest.approx(0.5)
    assert {s.window_phase for s in steps[99:]} >= {B, S}
    m = armed(Mode.MANUAL)
    assert fly(m, 0.01, 1, heave_norm=-0.5)[0].throttle_norm[4:] == pytest.approx((-0.5, -0.5))


def test_repeated_sample_time_is_handled():
    c = armed()
    a = c.step(0.5, imu(0.5), pilot(arm=True), 0.0)
    b = c.step(0.5, imu(0.5), pilot(arm=True, surge_norm=0.6), 0.0)  # event at the same stamp
    assert b.command_event and b.window_phase is B and b.time_in_window_s == 0.0
    assert b.throttle_norm[0] > 0.0
    held = c.step(0.5, imu(0.5), pilot(arm=True, surge_norm=0.6), 0.0)
    assert a.window_count + 1 == b.window_count
    # An out-of-order stamp is a dt = 0 step as well: the same output, the window not rewound.
    late = c.step(0.45, imu(0.45), pilot(arm=True, surge_norm=0.6), 0.0)
    assert late.throttle_norm == held.throttle_norm
    assert (late.window_phase, late.time_in_window_s, late.window_count) == (
        held.window_phase, held.time_in_window_s, held.window_count)


def test_pilot_lost_goes_neutral_and_reports_failsafe():
    c = armed()
    fly(c, 0.01, 10, surge_norm=0.5)
    s = c.step(0.2, imu(0.2), pilot(arm=True, surge_norm=0.5), 0.6)
    # Armed in failsafe, motors neutral, and the status says so.
    assert s.armed and not s.motors_live and s.throttle_norm == (0.0,) * 6
    assert s.failsafe is FailsafeState.PILOT_LOST
    s = c.step(0.3, imu(0.3), pilot(arm=True), 0.0)
    assert s.flight_mode is Mode.ASSIST and s.motors_live


def test_pid_in_stabilising_phase_option():
    on = armed(params=with_params({"window.pid_in_stabilising_phase": True}))
    off = armed(params=with_params({"window.pid_in_stabilising_phase": False}))
    for c, expect_force in ((on, True), (off, False)):
        for k in range(1, 100):  # settle the attitude filter on the tilted reading
            c.step(k * DT, imu(k * DT, pitch_rad=0.2), pilot(arm=True), 0.0)
        steps = [
            c.step(1 + k * DT, imu(1 + k * DT, pitch_rad=0.2), pilot(arm=True, surge_norm=0.5), 0.0)
            for k in range(20)
        ]
        assert all(s.balance_force_n < 0.0 for s in steps[:10])  # nose too high: less force
        assert all((s.balance_force_n < 0.0) == expect_force for s in steps[10:])


def test_pitch_target_and_error_reported():
    c = armed()
    s = fly(c, 0.01, 1, surge_norm=0.5)[0]
    assert s.pitch_target_rad == pytest.approx(0.5 * c.params.balancing.theta0_per_surge_rad)
    assert s.pitch_error_rad == pytest.approx(s.pitch_rad - s.pitch_target_rad)


def test_continuous_tracks_yaw_rate_all_the_time():
    c = armed(Mode.CONTINUOUS)
    s = fly(c, 0.01, 1, yaw_norm=1.0)[0]
    assert s.window_phase is ID and s.delivered_mz_n_m > 0.0
    s = c.step(0.02, imu(0.02, gyro=(0, 0, 1.0)), pilot(arm=True, yaw_norm=1.0), 0.0)
    assert s.delivered_mz_n_m < 0.0  # faster than the 0.5 rad/s setpoint: brake


def test_set_params_takes_effect_with_the_reset_rules():
    c = armed()
    fly(c, 0.01, 99)
    for k in range(50):
        c.step(1 + k * DT, imu(1 + k * DT, pitch_rad=0.05), pilot(arm=True, surge_norm=0.3), 0.0)
    count = fly(c, 1.5, 1, surge_norm=0.3)[0].window_count
    integral = c.law(Mode.ASSIST).integrators()["pitch"]
    assert integral != 0.0
    # A window change: the running window is abandoned, the count kept, the PID left alone.
    new = apply_param_update(
        c.params, {"window.window_s": 0.4, "window.balancing_s": 0.3, "window.stabilising_s": 0.1}
    )
    c.set_params(new)
    assert c.params is new
    assert c.law(Mode.ASSIST).integrators()["pitch"] == integral
    steps = fly(c, 2.0, 40, surge_norm=0.8)
    assert [s.window_phase for s in steps[:40]] == [B] * 30 + [S] * 10
    assert steps[0].window_count == count + 1
    # A gain change re-configures the laws with their state kept: no integrator restarts.
    before = {m: c.law(m).integrators() for m in FLIGHT_MODES}
    c.set_params(apply_param_update(c.params, {"balancing.ki_n_per_rad_s": 0.2}))
    assert {m: c.law(m).integrators() for m in FLIGHT_MODES} == before


def test_is_command_event():
    c = armed()
    p0 = pilot(arm=True)
    thr = c.params.events.threshold_norm
    assert not c.is_command_event(p0, pilot(arm=True, surge_norm=thr - 0.01))
    assert c.is_command_event(p0, pilot(arm=True, surge_norm=thr + 0.01))
    assert c.is_command_event(p0, pilot(arm=False))
    assert c.is_command_event(p0, pilot(arm=True, mode_request=Mode.MANUAL))
    # A stick moving on in the same direction is no new event, but a fast jump since the last
    # message still asks for a step at once (the thrust follows it), small creep does not.
    fly(c, 0.01, 5, surge_norm=0.5)
    p5 = pilot(arm=True, surge_norm=0.5)
    assert not c.is_command_event(p5, pilot(arm=True, surge_norm=0.52))
    assert c.is_command_event(p5, pilot(arm=True, surge_norm=0.5 + thr + 0.01))


def test_step_with_accelerometer_only_imu():
    c = armed()
    tilt = ImuSample(
        header=Header(source="driver", seq=0, stamp_s=0.01),
        gyro_rad_s=(0.0, 0.0, 0.0),
        accel_m_s2=(9.81 * math.sin(0.1), 0.0, -9.81 * math.cos(0.1)),
    )
    s = c.step(0.01, tilt, pilot(arm=True), 0.0)
    assert s.pitch_rad == pytest.approx(0.1)


def _pid_state(c: HybridController) -> tuple[float, ...]:
    """Every law's integrators, through the laws' interface."""
    return tuple(
        value for mode in sorted(FLIGHT_MODES) for value in c.law(mode).integrators().values()
    )


def test_out_of_order_stamp_is_a_zero_dt_step():
    c = armed()
    fly(c, 0.01, 30, surge_norm=0.6)
    tilted = imu(0.31, gyro=(0.0, 0.05, 0.02), pitch_rad=0.1)
    a = c.step(0.31, tilted, pilot(arm=True, surge_norm=0.6), 0.0)
    state = _pid_state(c)
    late = ImuSample(
        header=Header(source="driver", seq=0, stamp_s=0.25),
        gyro_rad_s=tilted.gyro_rad_s,
        accel_m_s2=tilted.accel_m_s2,
        attitude=tilted.attitude,
    )
    b = c.step(0.25, late, pilot(arm=True, surge_norm=0.6), 0.0)
    assert b.throttle_norm == a.throttle_norm
    assert b.time_in_window_s == a.time_in_window_s and b.window_phase is a.window_phase
    assert b.window_count == a.window_count and _pid_state(c) == state


@pytest.mark.parametrize("mode", [Mode.ASSIST, Mode.ASSIST_RATE, Mode.CONTINUOUS, Mode.MANUAL])
def test_repeating_a_step_at_the_same_stamp_changes_nothing(mode):
    c = armed(mode)
    for k in range(1, 60):  # tilted, turning, surging: every integrator is busy
        t = k * DT
        c.step(
            t,
            imu(t, gyro=(0.01, 0.05, 0.08), pitch_rad=0.15),
            pilot(arm=True, surge_norm=0.7, yaw_norm=0.2 if k < 30 else 0.4),
            0.0,
        )
    t = 0.6
    sample = imu(t, gyro=(0.01, 0.05, 0.08), pitch_rad=0.15)
    cmd = pilot(arm=True, surge_norm=0.7, yaw_norm=0.4)
    first = c.step(t, sample, cmd, 0.0)
    state = _pid_state(c)
    for _ in range(3):
        again = c.step(t, sample, cmd, 0.0)
        assert again == first
        assert _pid_state(c) == state


def _tilted_assist(params: ControllerParams, pitch_rad: float) -> HybridController:
    c = armed(params=params)
    for k in range(1, 100):  # settle the attitude filter on the tilted reading
        c.step(k * DT, imu(k * DT, pitch_rad=pitch_rad), pilot(arm=True), 0.0)
    return c


def test_only_a_surge_event_resets_the_pitch_integrator():
    # Windows back to back while the surge is held (preset held-repeat), so the integrator
    # builds up; a small error: the PID is not at its limit.
    c = _tilted_assist(apply_param_update(ControllerParams(), preset_values("held-repeat")), 0.1)
    ki = c.params.balancing.ki_n_per_rad_s
    t = 1.0
    for _ in range(40):  # surge held: windows back to back, the pitch integrator builds up
        c.step(t, imu(t, pitch_rad=0.1), pilot(arm=True, surge_norm=0.5), 0.0)
        t += DT
    assert abs(integral(c)) > 1e-3
    t += 0.09  # past the debounce: each event below is 0.1 s after the previous step
    events = (
        ({"surge_norm": 0.5, "yaw_norm": 0.5}, False),  # yaw: pitch target unchanged
        ({"surge_norm": 0.5, "yaw_norm": 0.5, "heave_norm": 0.4}, False),  # heave
        ({"surge_norm": 0.5, "yaw_norm": 0.5, "heave_norm": 0.4, "sway_norm": 0.3}, False),
        ({"surge_norm": 0.9, "yaw_norm": 0.5, "heave_norm": 0.4, "sway_norm": 0.3}, True),
    )
    for sticks, resets in events:
        before = integral(c)
        s = c.step(t, imu(t, pitch_rad=0.1), pilot(arm=True, **sticks), 0.0)
        assert s.command_event
        step_worth = ki * s.pitch_error_rad * 0.1
        expect = step_worth if resets else before + step_worth
        assert integral(c) == pytest.approx(expect, rel=1e-9), sticks
        t += 0.1


def test_translation_saturation_freezes_only_the_axis_that_caused_it():
    c = _tilted_assist(with_params({"balancing.planar_authority_fraction": 1.0}), -0.2)
    t = 1.0
    s = None
    for _ in range(5):  # full surge with a little sway: the translation saturates along x
        s = c.step(t, imu(t, pitch_rad=-0.2), pilot(arm=True, surge_norm=1.0, sway_norm=0.1), 0.0)
        t += DT
    assert s is not None and s.saturated
    assert c.saturation_signs == (1.0, 0.0)


def test_stabiliser_release_before_end_option():
    spin = (0.0, 0.0, 0.1)
    torques = {}
    for release in (0.0, 0.05):
        c = armed(params=with_params({"window.stabiliser_release_before_end_s": release}))
        steps = [
            c.step(
                0.01 + k * DT, imu(0.01 + k * DT, gyro=spin), pilot(arm=True, surge_norm=0.3), 0.0
            )
            for k in range(60)
        ]
        torques[release] = [
            (round(s.time_in_window_s, 3), s.stabiliser_torque_n_m)
            for s in steps
            if s.window_phase is S
        ]
    assert all(tq < 0.0 for _, tq in torques[0.0])  # the paper: pushes to the phase's end
    assert all((tq < 0.0) == (tw < 0.15 - 1e-9) for tw, tq in torques[0.05])
    assert any(tq == 0.0 for _, tq in torques[0.05])
    with pytest.raises(ValueError):
        with_params({"window.stabiliser_release_before_end_s": 0.15})
