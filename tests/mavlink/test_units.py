"""Pure units of the MAVLink bridge: names, modes, sticks, the per-vehicle link on a fake clock."""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

from schemas.common import ArmingState, FailsafeState, Header, Mode, WindowPhase
from schemas.controller import ControllerStatus
from schemas.stop import StopAction
from services.controller.params import (
    ControllerParams,
    apply_param_update,
    dotted_names,
    param_values,
)
from services.mavlink import messages
from services.mavlink.link import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    VehicleLink,
)
from services.mavlink.modes import BLIMP, COPTER, FLIGHT_MODES, IDENTITIES, identity
from services.mavlink.params import (
    MAV_PARAM_TYPE_UINT8,
    PARAM_ID_MAX_CHARS,
    SHORT_NAMES,
    SPECS,
    ParamTable,
    set_request,
)
from services.mavlink.sticks import INT16_MAX, ManualControl, ManualControlError, to_raw_sticks


# --- parameters -------------------------------------------------------------------------------
def test_every_controller_parameter_has_one_short_name_of_at_most_16_chars():
    names = [n for _, n in SHORT_NAMES]
    shorts = [s for s, _ in SHORT_NAMES]
    assert sorted(names) == sorted(dotted_names()), "add the new parameter here"
    assert len(set(shorts)) == len(shorts)
    assert all(len(s) <= PARAM_ID_MAX_CHARS and s == s.upper() for s in shorts)
    assert ParamTable.for_values(param_values(ControllerParams())).unmapped == ()


def test_ranges_come_from_the_controller_and_agree_with_its_validation():
    defaults = ControllerParams()
    for spec in SPECS:
        if spec.param_type == MAV_PARAM_TYPE_UINT8:
            assert spec.check(0.5) is not None and spec.check(1.0) is None
            assert spec.check(2.0) is not None
            continue
        for value in (spec.lower, spec.upper):
            if value is None:
                continue
            local_ok = spec.check(value) is None
            try:
                apply_param_update(defaults, set_request(spec, value))
                controller_ok = True
            except ValueError:
                controller_ok = False
            if not local_ok:  # whatever the bridge refuses, the controller refuses too
                assert not controller_ok, (spec.short_name, value)
        assert spec.check(math.nan) is not None
        assert spec.check((spec.upper or 0.0) + 1.0) is not None


def test_float32_values_come_back_as_the_decimal_typed():
    spec = next(s for s in SPECS if s.short_name == "WIN_BAL_T")
    as_float32 = 0.11999999731779099
    values = set_request(spec, as_float32)
    assert values == {"window.balancing_s": 0.12}
    window = apply_param_update(ControllerParams(), values).window  # the controller's one rule
    assert (window.balancing_s, window.stabilising_s) == (0.12, 0.08)


def test_a_window_set_keeps_the_balancing_phase():
    spec = next(s for s in SPECS if s.short_name == "WIN_T")
    values = set_request(spec, 0.3)
    assert values == {"window.window_s": 0.3}
    window = apply_param_update(ControllerParams(), values).window
    assert (window.window_s, window.balancing_s, window.stabilising_s) == (0.3, 0.1, 0.2)


def test_a_parameter_with_named_values_is_an_index():
    spec = next(s for s in SPECS if s.short_name == "WIN_HAND_BACK")
    assert spec.choices == ("repeat", "literal") and spec.param_type == MAV_PARAM_TYPE_UINT8
    assert spec.to_mavlink("literal") == 1.0 and spec.to_controller(1.0) == "literal"
    assert spec.check(1.0) is None and "0 repeat" in spec.check(2.0)
    apply_param_update(ControllerParams(), set_request(spec, 1.0))


def test_param_lookup_by_index_and_by_name():
    table = ParamTable.for_values(param_values(ControllerParams()))
    assert table.lookup("", 0)[1].short_name == "WIN_T"
    assert table.lookup("PIT_KD", -1)[1].name == "balancing.kd_n_s_per_rad"
    assert table.lookup("NOPE", -1) is None and table.lookup("", table.count) is None


# --- modes ------------------------------------------------------------------------------------
@pytest.mark.parametrize("ident", list(IDENTITIES.values()), ids=list(IDENTITIES))
def test_flight_modes_round_trip_and_failsafe_cannot_be_requested(ident):
    for mode in FLIGHT_MODES:
        assert ident.requested_mode(ident.custom_mode(mode)) is mode
    assert ident.requested_mode(ident.failsafe_number) is None
    assert ident.custom_mode(Mode.MANUAL, in_failsafe=True) == ident.failsafe_number


def test_mode_names_are_what_pymavlink_and_so_mavproxy_show():
    for ident in (BLIMP, COPTER):
        theirs = mavutil.mode_mapping_bynumber(ident.vehicle_type)
        for number, name in ident.mode_names.items():
            assert theirs[number] == name
    assert 100 not in mavutil.mode_mapping_bynumber(BLIMP.vehicle_type)  # ASSIST: a number
    assert BLIMP.gcs_name(Mode.MANUAL) == "MANUAL"
    assert BLIMP.gcs_name(Mode.ASSIST) == "Mode(100)"
    assert BLIMP.gcs_name(Mode.ASSIST, in_failsafe=True) == "LAND"
    assert COPTER.gcs_name(Mode.ASSIST_TURN) == "STABILIZE"
    with pytest.raises(ValueError, match="identity"):
        identity("px4")


# --- sticks -----------------------------------------------------------------------------------
def test_manual_control_axes():
    raw = to_raw_sticks(ManualControl(1, 1000, -500, 250, 1000))
    assert (raw.surge_norm, raw.sway_norm, raw.heave_norm, raw.yaw_norm) == (1.0, -0.5, 0.25, 1.0)
    unused = to_raw_sticks(ManualControl(1, INT16_MAX, INT16_MAX, INT16_MAX, INT16_MAX))
    assert unused.is_neutral()
    assert to_raw_sticks(ManualControl(1, 0, 0, 500, 0), z_centre_500=True).heave_norm == 0.0
    assert to_raw_sticks(ManualControl(1, 0, 0, 1000, 0), z_centre_500=True).heave_norm == 1.0


@pytest.mark.parametrize("bad", [ManualControl(1, 1001, 0, 0, 0), ManualControl(1, 0, -32768, 0, 0),
                                 ManualControl(1, 0, 0, -1, 0)])
def test_out_of_range_manual_control_is_refused_not_clamped(bad):
    with pytest.raises(ManualControlError):
        to_raw_sticks(bad, z_centre_500=bad.z == -1)


# --- the link on a fake clock -----------------------------------------------------------------
def status(t: float, mode: Mode = Mode.ASSIST_TURN, armed: bool = False,
           failsafe: FailsafeState = FailsafeState.OK,
           phase: WindowPhase = WindowPhase.IDLE) -> ControllerStatus:
    return ControllerStatus(
        header=Header(source="controller", seq=int(t * 100), stamp_s=t), flight_mode=mode,
        arming=ArmingState.ARMED if armed else ArmingState.DISARMED,
        window_phase=phase, time_in_window_s=0.0, window_count=0, pitch_rad=0.0,
        pitch_target_rad=0.0, pitch_error_rad=0.0, omega_z_rad_s=0.0, omega_y_rad_s=0.0,
        stabiliser_torque_n_m=0.0, stabiliser_u_n_m=0.0, balance_force_n=0.0,
        throttle_norm=(0.0,) * 6, saturated=False, failsafe=failsafe)


def run_link(link: VehicleLink, t0: float, t1: float, dt: float = 0.01) -> list:
    out = []
    t = t0
    while t < t1 - 1e-9:
        out.append((t, link.periodic(t)))
        t += dt
    return out


def test_manual_control_is_mapped_published_at_50_hz_then_falls_silent():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    taken = link.on_manual_control(ManualControl(3, 30, 600, 0, -1000), (255, 190), 0.0)
    assert taken.refused is None and len(taken.pilot) == 1  # out at once, on arrival
    ticks = run_link(link, 0.0, 1.0)
    published = [(t, c) for t, o in ticks for c in o.pilot]
    # 50 Hz keep-alive while fresh (hold 0.3 s), then nothing: no station heartbeat was
    # heard, so the controller's failsafe decides.
    assert 13 <= len(published) <= 16 and all(t <= 0.3 + 1e-9 for t, _ in published)
    last = published[-1][1]
    assert last.surge_norm == 0.0  # 3 % of stick: inside the pilot service's 5 % deadband
    assert last.sway_norm == pytest.approx((0.6 - 0.05) / 0.95)
    assert last.yaw_norm == -1.0 and last.header.source == "mavlink"


def test_a_second_ground_station_does_not_fly_while_the_first_does():
    link = VehicleLink("v", 3, BLIMP)
    assert link.on_manual_control(ManualControl(3, 500, 0, 0, 0), (255, 190), 0.0).refused \
        is None
    assert "is flying" in link.on_manual_control(ManualControl(3, -500, 0, 0, 0), (254, 1),
                                                 0.1).refused
    assert link.sticks.surge_norm == 0.5
    # the first went quiet: a deflected stick cannot take over, a centred one can (announced)
    out = link.on_manual_control(ManualControl(3, -500, 0, 0, 0), (254, 1), 1.0)
    assert "centre sticks to take over from 255" in out.refused
    assert [m.text for m in out.mavlink] == [out.refused] and not out.pilot
    out = link.on_manual_control(ManualControl(3, 0, 0, 0, 0), (254, 1), 1.1)
    assert out.refused is None and out.pilot
    assert [m.text for m in out.mavlink] == ["station 254 took over from station 255"]
    assert out.log == ["station 254 took over from station 255"]
    assert link.on_manual_control(ManualControl(3, -500, 0, 0, 0), (254, 1), 1.2).refused \
        is None
    assert "not 3" in link.on_manual_control(ManualControl(4, 0, 0, 0, 0), (254, 1),
                                             1.2).refused


def acks(out) -> list[tuple[int, int]]:
    return [(m.command, m.result) for m in out.mavlink if m.get_type() == "COMMAND_ACK"]


def test_arming_is_a_button_press_confirmed_by_the_controller():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    assert acks(link.on_arm(True, (255, 190), 0.0)) == []  # pending
    pressed = [c for _, o in run_link(link, 0.0, 0.2) for c in o.pilot]
    assert pressed and pressed[0].arm and not pressed[-1].arm and pressed[0].surge_norm == 0.0
    out = link.on_status(status(0.2, Mode.ASSIST, True), 0.2)
    assert acks(out) == [(400, MAV_RESULT_ACCEPTED)]
    texts = [m.text for m in out.mavlink if m.get_type() == "STATUSTEXT"]
    assert texts == ["mode ASSIST (Mode(100)), armed"]


def test_arming_with_a_deflected_stick_is_denied_and_an_unconfirmed_arm_fails():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    link.on_manual_control(ManualControl(3, 0, 0, 0, 400), (255, 190), 0.0)
    assert acks(link.on_arm(True, (255, 190), 0.01)) == [(400, MAV_RESULT_DENIED)]
    link.on_manual_control(ManualControl(3, 0, 0, 0, 0), (255, 190), 0.02)
    link.on_arm(True, (255, 190), 0.02)
    link.on_status(status(0.1), 0.1)  # still disarmed (another pilot holds the vehicle, say)
    late = [a for _, o in run_link(link, 0.1, 2.0) for a in acks(o)]
    assert late == [(400, MAV_RESULT_FAILED)]


def test_mode_requests_unknown_numbers_and_a_stale_vehicle():
    link = VehicleLink("v", 3, BLIMP)
    assert acks(link.on_mode(1, (255, 190), 0.0, 176)) == [(176, MAV_RESULT_FAILED)]
    link.on_status(status(0.0), 0.0)
    assert acks(link.on_mode(0, (255, 190), 0.0, 176)) == [(176, MAV_RESULT_DENIED)]  # LAND
    # Disarmed, a mode command only selects; ACCEPTED once the status shows the selection.
    assert acks(link.on_mode(1, (255, 190), 0.0, 176)) == []
    out = link.periodic(0.05)
    assert out.pilot[0].mode_request is Mode.MANUAL and not out.pilot[0].arm
    assert acks(link.on_status(status(0.06, Mode.MANUAL), 0.06)) == [(176, MAV_RESULT_ACCEPTED)]
    assert link.selected is Mode.MANUAL
    beat = link.periodic(1.2).mavlink[0]
    assert (beat.custom_mode, beat.base_mode & 128, beat.type, beat.autopilot) == (1, 0, 7, 3)


def test_heartbeat_system_status_and_sensor_health_follow_the_failsafe():
    link = VehicleLink("v", 3, BLIMP)
    # In failsafe the vehicle is armed with neutral motors: the heartbeat says armed, LAND,
    # CRITICAL (issue 20: it said DISARMED while a centred stick could resume flight).
    link.on_status(status(1.0, Mode.ASSIST, True, FailsafeState.PILOT_LOST), 1.0)
    out = link.periodic(1.0).mavlink
    beat, sys = (next(m for m in out if m.get_type() == k) for k in ("HEARTBEAT", "SYS_STATUS"))
    assert beat.custom_mode == 0 and beat.system_status == messages.mavlink.MAV_STATE_CRITICAL
    assert beat.base_mode & messages.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert not sys.onboard_control_sensors_health & messages.SENSOR_PILOT
    assert not sys.onboard_control_sensors_health & messages.SENSOR_IMU  # no IMU seen
    assert sys.onboard_control_sensors_health & messages.GEOFENCE_OK  # no "fence breach"
    assert not sys.onboard_control_sensors_present & messages.GEOFENCE_OK
    lost = link.periodic(4.5).mavlink  # vehicle unseen for 3.5 s: said so, once
    assert [m.text for m in lost if m.get_type() == "STATUSTEXT"] == [
        "vehicle v lost: no status or IMU for 3 s"]
    beat = next(m for m in lost if m.get_type() == "HEARTBEAT")
    assert beat.system_status == messages.mavlink.MAV_STATE_UNINIT and not beat.base_mode & 128
    assert not [m for m in link.periodic(5.6).mavlink if m.get_type() == "STATUSTEXT"]
    link.on_status(status(6.0), 6.0)
    back = link.periodic(6.0).mavlink
    assert "vehicle v back" in [m.text for m in back if m.get_type() == "STATUSTEXT"]


def test_window_phase_changes_are_named_values():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0, Mode.ASSIST, True), 0.0)
    out = link.on_status(status(0.01, Mode.ASSIST, True, phase=WindowPhase.BALANCING), 0.01)
    named = [m for m in out.mavlink if m.get_type() == "NAMED_VALUE_INT"]
    assert [(m.name, m.value, m.time_boot_ms) for m in named] == [("WIN_PHASE", 1, 10)]


def test_long_texts_are_chunked_and_short_ones_are_not():
    assert [m.id for m in messages.statustexts(4, "short", 7)] == [0]
    long = "x" * 120
    chunks = messages.statustexts(4, long, 7)
    assert [(m.id, m.chunk_seq, len(m.text)) for m in chunks] == [(7, 0, 50), (7, 1, 50),
                                                                  (7, 2, 20)]
    assert len(messages.statustexts(4, "y" * 100, 1)) == 3  # an empty chunk ends the text


def test_a_mode_selected_just_before_arming_goes_out_with_the_arm_press():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    link.on_mode(1, (255, 190), 0.0, 176)
    link.on_arm(True, (255, 190), 0.001)
    first = link.periodic(0.01).pilot[0]
    assert first.arm and first.mode_request is Mode.MANUAL


# --- stops and truthful acknowledgements (issue 20) -------------------------------------------
@pytest.mark.parametrize("force", [False, True])
def test_disarm_is_a_stop_and_accepted_only_once_the_status_shows_it(force):
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0, Mode.ASSIST, True), 0.0)  # armed by another pilot, say
    out = link.on_arm(False, (255, 190), 0.01, force=force)
    assert [(s.action, s.header.source) for s in out.stop] == [(StopAction.DISARM, "mavlink")]
    assert ("force disarm" in out.stop[0].reason) is force
    assert acks(out) == [] and out.pilot == []  # no button press: a stop of its own
    assert acks(link.on_status(status(0.02, Mode.ASSIST, True), 0.02)) == []
    assert acks(link.on_status(status(0.03, Mode.ASSIST, False), 0.03)) == [
        (400, MAV_RESULT_ACCEPTED)]


def test_a_disarm_goes_out_even_without_a_status_and_fails_if_never_confirmed():
    link = VehicleLink("v", 3, BLIMP)
    out = link.on_arm(False, (255, 190), 0.0)
    assert len(out.stop) == 1
    late = [a for _, o in run_link(link, 0.0, 2.0) for a in acks(o)]
    assert late == [(400, MAV_RESULT_FAILED)]


def test_flight_termination_is_a_terminate_stop_and_cannot_be_lifted():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0, Mode.ASSIST, True), 0.0)
    out = link.on_terminate(True, (255, 190), 0.01)
    assert [s.action for s in out.stop] == [StopAction.TERMINATE]
    assert acks(link.on_status(status(0.02, Mode.ASSIST, False), 0.02)) == [
        (185, MAV_RESULT_ACCEPTED)]
    out = link.on_terminate(False, (255, 190), 0.03)
    assert out.stop == [] and acks(out) == [(185, MAV_RESULT_DENIED)]


def test_an_arm_that_changes_nothing_is_not_accepted():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0, Mode.ASSIST, True), 0.0)
    out = link.on_arm(True, (255, 190), 0.01)
    assert acks(out) == [(400, MAV_RESULT_DENIED)] and out.pilot == []


def test_a_mode_command_is_never_an_arm_press():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    link.on_mode(2, (255, 190), 0.0, 176)
    pressed = [c for _, o in run_link(link, 0.0, 0.3) for c in o.pilot]
    assert pressed and not any(c.arm for c in pressed)
