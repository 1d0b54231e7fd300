"""Pure units of the bridge's newer inputs and outputs: RC_CHANNELS_OVERRIDE with ArduPilot's
conventions, ground-station heartbeats, throttle-down arming, rates, the bridge's parameters,
positions and modes, the udpin sender check, the signing key. Fake clock throughout."""

from __future__ import annotations

import hashlib
import math

import pytest
from pymavlink.dialects.v20 import development as mavlink_dev

from schemas.common import Header, Mode
from schemas.truth import VehicleTruth
from services.mavlink import messages, rates
from services.mavlink.bridge_params import SPECS as BRIDGE_SPECS
from services.mavlink.link import MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, VehicleLink
from services.mavlink.modes import BLIMP, COPTER
from services.mavlink.peers import PeerGuard
from services.mavlink.service import signing_key
from services.mavlink.sticks import (
    UINT16_MAX,
    ManualControl,
    ManualControlError,
    RcChannel,
    RcMap,
    merge_override,
    override_sticks,
)
from tests.mavlink.test_units import acks, run_link, status

IGNORE = UINT16_MAX
GCS = (255, 190)


def rc(*pwm: int) -> tuple[int, ...]:
    """chan1..chan18: the given ones, the rest 0 (chan1-8: release; chan9-18: ignore)."""
    return tuple(pwm) + (0,) * (18 - len(pwm))


# --- RC_CHANNELS_OVERRIDE -----------------------------------------------------------------------
def test_pwm_maps_around_the_trim_with_the_deadzone():
    ch = RcChannel(1100, 1500, 1900, 0)
    assert (ch.norm(1100), ch.norm(1500), ch.norm(1900), ch.norm(1700)) == (-1.0, 0.0, 1.0, 0.5)
    assert ch.norm(1000) == -1.0 and ch.norm(2000) == 1.0  # past the calibrated end: the end
    dz = RcChannel(1100, 1500, 1900, 30)
    assert dz.norm(1525) == 0.0 and dz.norm(1470) == 0.0
    assert dz.norm(1900) == 1.0 and dz.norm(1530 + 185) == pytest.approx(0.5)
    assert RcChannel(1000, 1600, 2000).norm(1300) == pytest.approx(-0.5)  # an off-centre trim


def test_override_release_and_ignore_semantics():
    state = merge_override((), rc(1600, 1400, 1800, 1500))
    assert state[:4] == (1600, 1400, 1800, 1500) and state[4:] == (None,) * 14
    # UINT16_MAX ignores a channel (kept); 0 releases chan1-8 (reads trim)
    later = merge_override(state, rc(IGNORE, 0, IGNORE, IGNORE))
    assert later[:4] == (1600, None, 1800, 1500)
    # chan9-18: 0 and UINT16_MAX ignore, UINT16_MAX - 1 releases
    high = merge_override((None,) * 9 + (1700,), (IGNORE,) * 8 + (0, 0) + (IGNORE,) * 8)
    assert high[9] == 1700
    high = merge_override(high, (IGNORE,) * 9 + (UINT16_MAX - 1,) + (IGNORE,) * 8)
    assert high[9] is None
    assert merge_override((), (1600, 1500))[:2] == (1600, 1500)  # a MAVLink 1 sender's 8


@pytest.mark.parametrize("bad", [799, 2201, 5000, 65533])
def test_a_pwm_that_is_no_pulse_refuses_the_whole_override(bad):
    with pytest.raises(ManualControlError, match="not a PWM"):
        merge_override((), rc(1500, 1500, bad, 1500))


def test_rcmap_channels_and_arducopter_stick_directions():
    sticks = override_sticks(merge_override((), rc(1900, 1100, 1700, 1300)), RcMap())
    # roll right = sway right, pitch forward (low PWM) = surge forward, throttle up, yaw left
    assert (sticks.sway_norm, sticks.surge_norm, sticks.heave_norm, sticks.yaw_norm) == \
        (1.0, 1.0, 0.5, -0.5)
    moved = RcMap(roll=5, pitch=6, throttle=7, yaw=8)
    sticks = override_sticks(merge_override((), rc(1500, 1500, 1500, 1500, 1900, 1100, 1500,
                                                   1700)), moved)
    assert (sticks.sway_norm, sticks.surge_norm, sticks.yaw_norm) == (1.0, 1.0, 0.5)
    assert RcMap(roll=1, pitch=1).check() is not None


def test_an_override_flies_at_once_then_times_out_to_centred():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0, Mode.MANUAL, True), 0.0)
    out = link.on_rc_override(rc(1500, 1100, 1500, 1500), GCS, 0.0)  # pitch forward
    assert out.refused is None and out.pilot[0].header.source == "mavlink"
    published = [(t, c) for t, o in run_link(link, 0.0, 1.5) for c in o.pilot]
    assert published[-1][1].surge_norm > 0.9  # the rate limit has let it through
    # RC_OVERRIDE_TIME 1 s, no station heartbeat: silent after it (controller's failsafe)
    assert max(t for t, _ in published) <= 1.0 + 1e-9
    bad = link.on_rc_override(rc(1500, 3000), GCS, 1.6)
    assert "not a PWM" in bad.refused and link.counters["rc_override_refused"] == 1


def test_a_station_alive_without_sticks_holds_centred_sticks_and_its_loss_is_silence():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    link.on_station_heartbeat(255, 0.0)
    link.on_arm(True, GCS, 0.0)  # MAVProxy's `arm throttle`: no stick stream follows
    link.on_status(status(0.2, Mode.ASSIST_TURN, True), 0.2)
    t = 0.2
    beats = 0.0
    published = []
    while t < 8.0:
        if t - beats >= 1.0 and t < 4.0:  # heartbeats at 1 Hz until t = 4
            beats = t
            link.on_station_heartbeat(255, t)
        link.on_status(status(t, Mode.ASSIST_TURN, True), t)
        published += [(t, c) for c in link.periodic(t).pilot]
        t += 0.01
    last = max(t for t, _ in published)
    assert beats + 3.0 - 0.02 <= last <= beats + 3.0 + 0.02  # FS_GCS_TIMEOUT (3 s) after it
    held = [c for t, c in published if 1.0 < t < 6.0]
    assert held and all((c.surge_norm, c.sway_norm, c.heave_norm, c.yaw_norm) == (0, 0, 0, 0)
                        for c in held)
    gaps = [b - a for (a, _), (b, _) in zip(published, published[1:], strict=False)]
    assert max(gaps) <= 0.03  # the 50 Hz keep-alive, no hole for the controller's 0.5 s timer


def test_copter_arms_with_the_throttle_down_and_catches_heave_at_centre():
    link = VehicleLink("v", 3, COPTER)
    link.on_status(status(0.0), 0.0)
    link.on_manual_control(ManualControl(3, 0, 0, 0, 0), GCS, 0.0)  # z=0: throttle down
    out = link.on_arm(True, GCS, 0.01)
    assert acks(out) == [] and "throttle down" in out.mavlink[0].text
    link.on_status(status(0.02), 0.02)  # still disarmed while the press goes out
    pressed = [c for _, o in run_link(link, 0.01, 0.3) for c in o.pilot]
    assert pressed[0].arm and all(c.heave_norm == 0.0 for c in pressed)
    link.on_status(status(0.3, Mode.ASSIST_TURN, True), 0.3)
    link.on_manual_control(ManualControl(3, 0, 0, 250, 0), GCS, 0.35)  # still below centre
    assert all(c.heave_norm == 0.0 for _, o in run_link(link, 0.35, 0.5) for c in o.pilot)
    out = link.on_manual_control(ManualControl(3, 0, 0, 500, 0), GCS, 0.5)  # centre: caught
    assert "heave follows" in out.mavlink[0].text
    link.on_manual_control(ManualControl(3, 0, 0, 1000, 0), GCS, 0.55)
    assert max(c.heave_norm for _, o in run_link(link, 0.55, 1.0) for c in o.pilot) > 0.5


def test_blimp_refuses_a_throttle_down_arm_with_the_reason():
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    link.on_manual_control(ManualControl(3, 0, 0, -1000, 0), GCS, 0.0)
    out = link.on_arm(True, GCS, 0.01)
    assert acks(out) == [(400, MAV_RESULT_DENIED)]
    assert "throttle down" in out.mavlink[1].text
    link.on_rc_override(rc(1500, 1500, 1500, 1500), GCS, 0.02)  # centred: fine
    link.on_status(status(0.02), 0.02)
    assert acks(link.on_arm(True, GCS, 0.03)) == []  # pending the controller's confirmation
    assert acks(link.on_status(status(0.2, Mode.ASSIST_TURN, True), 0.2)) == [
        (400, MAV_RESULT_ACCEPTED)]


# --- rates and the bridge's parameters -------------------------------------------------------
def test_message_intervals_and_data_streams_within_bounds():
    r = rates.Rates()
    assert r.interval_s(rates.MSG_ATTITUDE) == 0.1
    r.set_interval(rates.MSG_ATTITUDE, 50_000)
    assert r.interval_s(rates.MSG_ATTITUDE) == 0.05
    with pytest.raises(rates.RateError, match="outside"):
        r.set_interval(rates.MSG_ATTITUDE, 1000)  # 1 kHz
    with pytest.raises(rates.RateError, match="not one"):
        r.set_interval(9999, 100_000)
    r.set_interval(rates.MSG_ATTITUDE, -1)
    assert r.interval_s(rates.MSG_ATTITUDE) is None
    r.set_interval(rates.MSG_ATTITUDE, 0)
    assert r.interval_s(rates.MSG_ATTITUDE) == 0.1
    r.request_stream(rates.STREAM_ALL, 200.0, True)  # Mission Planner may ask a lot: clamped
    assert r.interval_s(rates.MSG_GLOBAL_POSITION_INT) == rates.MIN_INTERVAL_S
    r.request_stream(rates.STREAM_POSITION, 2.0, True)
    assert r.stream_rate_hz(rates.STREAM_POSITION) == 2.0
    r.request_stream(rates.STREAM_EXTRA1, 4.0, False)
    assert r.interval_s(rates.MSG_ATTITUDE) is None
    due = [m for t in range(100) for m in r.due(t * 0.01) if m == rates.MSG_LOCAL_POSITION_NED]
    assert len(due) == 2  # 2 Hz over one second


def test_bridge_parameters_set_refuse_and_read_only():
    link = VehicleLink("v", 3, BLIMP)
    p = link.params
    names = [s.short_name for s in BRIDGE_SPECS]
    assert len(names) == len(set(names)) and all(len(n) <= 16 for n in names)
    assert p.value("SYSID_THISMAV") == 3 and p.value("ARMING_CHECK") == 1
    assert p.set("RCMAP_YAW", 6) is None and p.rcmap.yaw == 6
    assert "four different" in p.set("RCMAP_ROLL", 6)
    assert p.set("RC3_DZ", 40) is None and p.rcmap.channels[2].dz_us == 40
    assert "MIN < TRIM < MAX" in p.set("RC2_MIN", 1600)
    assert "read-only" in p.set("ARMING_CHECK", 0) and p.set("ARMING_CHECK", 1) is None
    assert "read-only" in p.set("SYSID_THISMAV", 9)
    assert "out of range" in p.set("FS_GCS_TIMEOUT", 60)
    assert p.set("SR0_POSITION", 10) is None
    assert p.rates.interval_s(rates.MSG_LOCAL_POSITION_NED) == pytest.approx(0.1)
    assert "whole number" in p.set("RC1_TRIM", 1500.5)
    assert "finite" in p.set("RC1_TRIM", math.nan)


# --- position, HUD, modes -----------------------------------------------------------------------
def truth(t: float, position=(1.0, 2.0, -3.0), yaw=math.pi / 2) -> VehicleTruth:
    q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    return VehicleTruth(header=Header(source="sim", seq=0, stamp_s=t), position_m=position,
                        attitude=q, velocity_body_m_s=(1.0, 0.0, 0.0),
                        rate_body_rad_s=(0.0, 0.0, 0.0), roll_rad=0.0, pitch_rad=0.0,
                        yaw_rad=yaw, thrust_n=(0.0,) * 6)


def test_positions_from_the_sim_truth_around_the_configured_origin():
    from services.mavlink.link import LinkConfig

    link = VehicleLink("v", 3, BLIMP, LinkConfig(origin_lat_deg=48.0, origin_lon_deg=11.0,
                                                 origin_alt_m=500.0))
    link.on_status(status(1.0), 1.0)
    assert link.build(rates.MSG_LOCAL_POSITION_NED, 1.0) is None  # no position source yet
    sys = link.build(rates.MSG_SYS_STATUS, 1.0)
    assert not sys.onboard_control_sensors_present & messages.SENSOR_TRUTH
    link.on_truth(truth(1.0), 1.0)
    local = link.build(rates.MSG_LOCAL_POSITION_NED, 1.0)
    assert (local.x, local.y, local.z) == (1.0, 2.0, -3.0)
    assert (local.vx, local.vy) == pytest.approx((0.0, 1.0), abs=1e-9)  # nose east, forward
    glob = link.build(rates.MSG_GLOBAL_POSITION_INT, 1.0)
    assert glob.lat == round((48.0 + math.degrees(1.0 / messages.EARTH_RADIUS_M)) * 1e7)
    assert glob.lon > 11.0e7 and glob.alt == 503_000 and glob.relative_alt == 3000
    assert glob.hdg == 9000 and glob.vy == 100
    home = link.build(rates.MSG_HOME_POSITION, 1.0)
    assert (home.latitude, home.longitude, home.altitude) == (480_000_000, 110_000_000,
                                                              500_000)
    hud = link.build(rates.MSG_VFR_HUD, 1.0)
    assert hud.heading == 90 and hud.groundspeed == pytest.approx(1.0) and hud.alt == 503.0
    sys = link.build(rates.MSG_SYS_STATUS, 1.0)
    assert sys.onboard_control_sensors_health & messages.SENSOR_TRUTH
    assert link.build(rates.MSG_LOCAL_POSITION_NED, 2.0) is None  # truth stale: absent again
    battery = link.build(rates.MSG_BATTERY_STATUS, 2.0)
    assert battery.battery_remaining == -1 and battery.voltages[0] == UINT16_MAX


def test_available_and_current_modes_list_only_what_exists():
    modes = [messages.available_modes(BLIMP, i) for i in range(1, 7)]
    assert {m.number_modes for m in modes} == {6}
    assert [m.custom_mode for m in modes] == [0, 1, 2, 100, 101, 102]
    assert [m.mode_name for m in modes] == ["FAILSAFE", "MANUAL", "CONTINUOUS", "ASSIST",
                                            "ASSIST_RATE", "ASSIST_TURN"]
    assert modes[0].properties == mavlink_dev.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    # they encode as MAVLink 2 and decode with a dialect that has them
    mav = mavlink_dev.MAVLink(None, 1, 1)
    packed = modes[1].pack(mav)
    assert mavlink_dev.MAVLink(None).decode(bytearray(packed)).mode_name == "MANUAL"
    link = VehicleLink("v", 3, BLIMP)
    link.on_status(status(0.0), 0.0)
    link.on_mode(1, GCS, 0.0, 176)
    link.on_status(status(0.01, Mode.MANUAL), 0.01)  # the controller shows the selection
    current = link.build(rates.MSG_CURRENT_MODE, 0.01)
    assert (current.custom_mode, current.intended_custom_mode) == (1, 1)


def test_udpin_reads_one_peer_until_it_falls_silent():
    guard = PeerGuard(release_s=3.0)
    assert guard.accept(("127.0.0.1", 5000), 0.0) == (True, "ground station at 127.0.0.1:5000")
    assert guard.accept(("127.0.0.1", 6000), 1.0) == (False, None)
    assert guard.accept(("127.0.0.1", 5000), 2.0) == (True, None)
    ok, text = guard.accept(("127.0.0.1", 6000), 5.5)
    assert ok and "5000 was silent" in text


def test_the_signing_key_is_mavproxys_passphrase_hash_or_hex():
    assert signing_key("blimp-secret\n") == hashlib.sha256(b"blimp-secret").digest()
    assert signing_key("ab" * 32) == bytes([0xAB] * 32)
