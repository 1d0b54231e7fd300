"""pymavlink as the ground station against a real sim over loopback UDP (`blimp mavlink`)."""

from __future__ import annotations

import math
import statistics
import threading
import time

import pytest

from schemas.common import FailsafeState, Header, Mode
from schemas.pilot import PilotCommand
from schemas.topics import PILOT_COMMAND
from services.controller.attitude import euler_from_quaternion
from tests.helpers.vehicle_state import flying
from tests.mavlink.conftest import Session, Sticks, query_params, wait_status
from tests.mavlink.gcs import mavlink

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(120)]
ARM, SET_MODE = 400, 176


def disarmed(session: Session) -> None:
    """Start each test disarmed (a failsafe may still be running from the previous one)."""
    statuses = session.rec.get("controller_status")
    if statuses and not statuses[-1].armed:
        return
    with Sticks(session.arrivals, session.gcs, session.sysid):
        t = session.gcs.command(session.sysid, ARM, 0)
        session.gcs.ack(ARM, t)
    wait_status(session, lambda s: not s.armed)


def _until(what: str, condition, timeout_s: float = 15.0) -> None:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"{what}: not within {timeout_s:g} s"
        time.sleep(0.02)


def _bridge_beats(session: Session) -> list:
    return [b for b in session.rec.get("heartbeat") if b.service == "mavlink"]


def _bridge_counter(session: Session, name: str) -> int:
    beats = _bridge_beats(session)
    return beats[-1].counters.get(name, 0) if beats else 0


def _wait_bridge_beat(session: Session, predicate, timeout_s: float = 10.0):  # noqa: ANN001,ANN202
    """The first heartbeat of the bridge that satisfies `predicate`, waited for."""
    deadline = time.monotonic() + timeout_s
    while True:
        matching = [b for b in _bridge_beats(session) if predicate(b)]
        if matching:
            return matching[0]
        assert time.monotonic() < deadline, f"no such bridge heartbeat within {timeout_s} s"
        time.sleep(0.05)


def test_heartbeat_and_attitude_arrive_at_their_rates_and_match_the_bus(session: Session):
    t0 = time.monotonic()

    def beats_of_7() -> list:
        return [(t, m) for t, m in session.gcs.timed("HEARTBEAT", t0) if m.get_srcSystem() == 7]

    # Enough of each stream to measure its rate (4 beats: 3 gaps), counted, not slept for.
    _until("4 HEARTBEATs, 3 SYS_STATUS, 30 ATTITUDE", lambda: len(beats_of_7()) >= 4
           and len(session.gcs.get("SYS_STATUS", t0)) >= 3
           and len(session.gcs.get("ATTITUDE", t0)) >= 30)
    beats = beats_of_7()
    assert len(beats) >= 3
    gaps = [b[0] - a[0] for a, b in zip(beats, beats[1:], strict=False)]
    assert 0.8 <= statistics.median(gaps) <= 1.2, gaps  # 1 Hz
    print(f"HEARTBEAT gaps median {statistics.median(gaps):.3f} s over {len(gaps)}")
    beat = beats[-1][1]
    assert (beat.type, beat.autopilot) == (mavlink.MAV_TYPE_AIRSHIP,
                                           mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert beat.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert len(session.gcs.get("SYS_STATUS", t0)) >= 3
    attitudes = session.gcs.get("ATTITUDE", t0)
    stamps = [a.time_boot_ms for a in attitudes]
    # 10 Hz on the vehicle clock (the IMU stamps the bridge forwards)
    spacing = statistics.median([b - a for a, b in zip(stamps, stamps[1:], strict=False)])
    print(f"ATTITUDE: {len(attitudes)}, median spacing {spacing} ms (vehicle clock)")
    assert 80 <= spacing <= 120
    imus = {round(m.header.stamp_s * 1000): m for m in session.rec.get("imu")}
    matched = 0
    for a in attitudes:
        imu = imus.get(a.time_boot_ms)
        if imu is None:
            continue
        roll, pitch, yaw = euler_from_quaternion(imu.attitude)
        assert (a.roll, a.pitch, a.yaw) == pytest.approx((roll, pitch, yaw), abs=1e-5)
        assert a.yawspeed == pytest.approx(imu.gyro_rad_s[2], abs=1e-5)
        matched += 1
    assert matched >= len(attitudes) - 2, (matched, len(attitudes))


def test_arming_mode_changes_and_disarming_are_acknowledged(session: Session):
    gcs, sysid = session.gcs, session.sysid
    disarmed(session)
    with Sticks(session.arrivals, gcs, sysid):
        t = gcs.command(sysid, SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2)
        assert gcs.ack(SET_MODE, t).result == mavlink.MAV_RESULT_ACCEPTED  # selection, disarmed
        t = gcs.command(sysid, ARM, 1)
        assert gcs.ack(ARM, t).result == mavlink.MAV_RESULT_ACCEPTED
        wait_status(session, lambda s: flying(s, Mode.CONTINUOUS), timeout_s=2)
        gcs.wait_for("HEARTBEAT", lambda m: m.base_mode & 128 and m.custom_mode == 2, since=t)
        gcs.wait_for("STATUSTEXT", lambda m: "CONTINUOUS" in m.text, since=t)
        t = gcs.command(sysid, SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 1)
        assert gcs.ack(SET_MODE, t).result == mavlink.MAV_RESULT_ACCEPTED
        wait_status(session, lambda s: flying(s, Mode.MANUAL), timeout_s=2)
        t = time.monotonic()
        gcs.conn.mav.set_mode_send(sysid, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 100)
        assert gcs.ack(11, t).result == mavlink.MAV_RESULT_ACCEPTED  # SET_MODE message
        wait_status(session, lambda s: flying(s, Mode.ASSIST), timeout_s=2)
        t = gcs.command(sysid, SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0)
        assert gcs.ack(SET_MODE, t).result == mavlink.MAV_RESULT_DENIED  # LAND = FAILSAFE
        t = gcs.command(sysid, 9999)
        assert gcs.ack(9999, t).result == mavlink.MAV_RESULT_UNSUPPORTED
        t = gcs.command(sysid, ARM, 0)
        assert gcs.ack(ARM, t).result == mavlink.MAV_RESULT_ACCEPTED
        wait_status(session, lambda s: not s.armed, timeout_s=2)


def test_parameters_list_read_set_and_a_refusal(session: Session):
    gcs, sysid = session.gcs, session.sysid
    t = time.monotonic()
    gcs.conn.mav.param_request_list_send(sysid, 1)
    first = gcs.wait_for("PARAM_VALUE", since=t)
    deadline = time.monotonic() + 5
    while len(gcs.get("PARAM_VALUE", t)) < first.param_count and time.monotonic() < deadline:
        time.sleep(0.05)
    values = gcs.get("PARAM_VALUE", t)
    assert sorted(v.param_index for v in values) == list(range(first.param_count))
    by_name = {v.param_id: v for v in values}
    assert by_name["PIT_KD"].param_value == pytest.approx(0.45)
    assert by_name["WIN_PID_STAB"].param_type == mavlink.MAV_PARAM_TYPE_UINT8
    # "literal" (the paper's reading, ASSIST's default), the index of a named value
    assert by_name["WIN_HAND_BACK"].param_value == 1.0
    t = time.monotonic()
    gcs.conn.mav.param_request_read_send(sysid, 1, b"STB_RELEASE_T", -1)
    read = gcs.wait_for("PARAM_VALUE", since=t)
    expected = ("STB_RELEASE_T", by_name["STB_RELEASE_T"].param_index)
    assert (read.param_id, read.param_index) == expected
    # a set, acknowledged with the new value, and seen by the controller's own queryable
    t = gcs.param_set(sysid, "WIN_BAL_T", 0.12)
    got = gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "WIN_STAB_T", since=t)
    assert got.param_value == pytest.approx(0.08)
    assert gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "WIN_BAL_T",
                        since=t).param_value == pytest.approx(0.12)
    # a refusal: out of range, the old value comes back with a PARAM_ERROR and a reason
    t = gcs.param_set(sysid, "PIT_KP", 50.0)
    error = gcs.wait_for("PARAM_ERROR", since=t)
    assert error.param_id == "PIT_KP" and error.error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "PIT_KP",
                        since=t).param_value == pytest.approx(0.6)
    assert "out of range" in gcs.wait_for("STATUSTEXT", lambda m: "PIT_KP" in m.text,
                                          since=t).text
    # a refusal by the controller's cross-field rule (release > stabilising phase)
    t = gcs.param_set(sysid, "STB_RELEASE_T", 0.09)
    gcs.wait_for("PARAM_ERROR", lambda m: m.param_id == "STB_RELEASE_T", since=t)
    t = gcs.param_set(sysid, "NO_SUCH_PARAM", 1.0)
    assert gcs.wait_for("PARAM_ERROR", since=t).error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
    t = gcs.param_set(sysid, "WIN_BAL_T", 0.1)  # back to the paper's
    gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "WIN_STAB_T", since=t)
    # capabilities and the (empty) mission
    t = gcs.command(sysid, mavlink.MAV_CMD_REQUEST_MESSAGE, 148)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE, t).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait_for("AUTOPILOT_VERSION", since=t)
    t = time.monotonic()
    gcs.conn.mav.mission_request_list_send(sysid, 1)
    assert gcs.wait_for("MISSION_COUNT", since=t).count == 0


def statustext(session: Session, containing: str, since: float, timeout_s: float = 5.0) -> str:
    """The whole text of a (possibly chunked) STATUSTEXT whose first chunk has `containing`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        texts = session.gcs.get("STATUSTEXT", since)
        for first in texts:
            if containing in first.text:
                chunks = [m for m in texts if first.id and m.id == first.id] or [first]
                return "".join(m.text for m in sorted(chunks, key=lambda m: m.chunk_seq))
        time.sleep(0.05)
    raise AssertionError(f"no STATUSTEXT with {containing!r} within {timeout_s} s")


def test_a_safety_parameter_is_locked_while_armed_and_set_once_disarmed(session: Session):
    gcs, sysid = session.gcs, session.sysid
    disarmed(session)
    wait_status(session, lambda s: not s.armed, timeout_s=10)  # a failsafe is armed
    with Sticks(session.arrivals, gcs, sysid):
        t = gcs.command(sysid, ARM, 1)
        assert gcs.ack(ARM, t).result == mavlink.MAV_RESULT_ACCEPTED
        wait_status(session, lambda s: s.armed, timeout_s=2)
        t = gcs.param_set(sysid, "FS_PILOT_T", 0.6)
        error = gcs.wait_for("PARAM_ERROR", lambda m: m.param_id == "FS_PILOT_T", since=t)
        assert error.error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
        assert gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "FS_PILOT_T",
                            since=t).param_value == pytest.approx(0.5)
        assert statustext(session, "FS_PILOT_T refused", t) == (
            "FS_PILOT_T refused: safety.pilot_timeout_s cannot change while armed: disarm first")
        t = gcs.param_set(sysid, "PIT_KI", 0.31)  # a gain may change while armed
        assert gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "PIT_KI",
                            since=t).param_value == pytest.approx(0.31)
        t = gcs.command(sysid, ARM, 0)
        assert gcs.ack(ARM, t).result == mavlink.MAV_RESULT_ACCEPTED
        wait_status(session, lambda s: not s.armed, timeout_s=2)
    t = gcs.param_set(sysid, "FS_PILOT_T", 0.6)
    assert gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "FS_PILOT_T",
                        since=t).param_value == pytest.approx(0.6)
    assert query_params(session)["safety.pilot_timeout_s"] == pytest.approx(0.6)
    # the window alone keeps the balancing phase: the controller's rule, echoed to the station
    t = gcs.param_set(sysid, "WIN_T", 0.3)
    assert gcs.wait_for("PARAM_VALUE", lambda m: m.param_id == "WIN_STAB_T",
                        since=t).param_value == pytest.approx(0.2)
    for name, value in (("FS_PILOT_T", 0.5), ("PIT_KI", 0.3), ("WIN_T", 0.2)):  # as it was
        t = gcs.param_set(sysid, name, value)
        gcs.wait_for("PARAM_VALUE", lambda m, n=name: m.param_id == n, since=t)
    values = query_params(session)
    assert (values["safety.pilot_timeout_s"], values["window.stabilising_s"]) == (0.5, 0.1)


def test_manual_control_flies_the_sim_blimp_and_losing_it_fires_the_failsafe(session: Session):
    gcs, sysid = session.gcs, session.sysid
    disarmed(session)
    with Sticks(session.arrivals, gcs, sysid) as sticks:
        t = gcs.command(sysid, SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 1)
        gcs.ack(SET_MODE, t)
        t = gcs.command(sysid, ARM, 1)
        assert gcs.ack(ARM, t).result == mavlink.MAV_RESULT_ACCEPTED
        wait_status(session, lambda s: s.armed and flying(s, Mode.MANUAL), timeout_s=2)
        start = session.rec.get("sim_truth")[-1]
        heading = start.yaw_rad

        def along_m(truth) -> float:  # noqa: ANN001
            dx = truth.position_m[0] - start.position_m[0]
            dy = truth.position_m[1] - start.position_m[1]
            return dx * math.cos(heading) + dy * math.sin(heading)

        pushed = time.monotonic()
        sticks.axes = (800, 0, 0, 0)  # forward: until the blimp moves ahead (or 15 s)
        _until("the blimp moves ahead", lambda: (
            (t := session.rec.get("sim_truth")[-1]).velocity_body_m_s[0] > 0.05
            and along_m(t) > 0.1), 15.0)
        ahead = session.rec.get("sim_truth")[-1]
        sticks.axes = (0, 0, 0, 800)  # yaw right: until it turns nose right (or 15 s)
        _until("the blimp turns right",
               lambda: session.rec.get("sim_truth")[-1].rate_body_rad_s[2] > 0.05, 15.0)
        turning = session.rec.get("sim_truth")[-1]
        recent = session.rec.get("controller_status")[-150:]
        assert all(s.failsafe is FailsafeState.OK for s in recent), \
            [(s.header.stamp_s, s.failsafe.value, s.pilot_age_s) for s in recent
             if s.failsafe is not FailsafeState.OK][:3]
        centred_at = time.monotonic()
        sticks.axes = (0, 0, 0, 0)
        _until("a centred PilotCommand from the bridge", lambda: any(
            a >= centred_at and p.header.source == "mavlink" and abs(p.surge_norm) < 1e-6
            and abs(p.yaw_norm) < 1e-6 for a, p in session.arrivals.get("pilot")), 5.0)
    # the stream stopped when the with-block ended: the bridge falls silent, the controller
    # goes FAILSAFE on its own pilot timeout (0.5 s)
    last_sent = sticks.last_sent
    wait_status(session, lambda s: s.failsafe is FailsafeState.PILOT_LOST, timeout_s=5)
    along = along_m(ahead)
    assert ahead.velocity_body_m_s[0] > 0.05 and along > 0.1, (ahead.velocity_body_m_s, along)
    assert turning.rate_body_rad_s[2] > 0.05, turning.rate_body_rad_s  # nose right
    pilots = [(t, p) for t, p in session.arrivals.get("pilot") if p.header.source == "mavlink"]
    last_pilot = max(t for t, _ in pilots)
    # `arrivals` and `rec` are two subscribers, each decoded on its own mailbox thread: the one
    # wait_status watched may be ahead of this one by a few milliseconds.
    deadline = time.monotonic() + 2.0
    while not (lost_at := [t for t, s in session.arrivals.get("status")
                           if s.failsafe is FailsafeState.PILOT_LOST and t > last_pilot]):
        assert time.monotonic() < deadline, "the PILOT_LOST status never reached `arrivals`"
        time.sleep(0.02)
    lost = min(lost_at)
    forward = min(t for t, p in pilots if t > pushed and p.surge_norm > 0.5)
    print(f"stick pushed -> PilotCommand on the bus within {forward - pushed:.3f} s "
          "(includes up to 40 ms until the 25 Hz stick stream sends it)")
    hold, timeout = last_pilot - last_sent, lost - last_pilot
    print(f"MANUAL_CONTROL stop -> last PilotCommand {hold:.3f} s; -> FAILSAFE {timeout:.3f} s")
    assert 0.15 <= hold <= 0.5  # manual_control_hold_s = 0.3
    assert 0.45 <= timeout <= 0.9  # pilot_timeout_s = 0.5 plus at most a few IMU periods
    gcs.wait_for("STATUSTEXT", lambda m: "FAILSAFE" in m.text, since=last_sent)
    gcs.wait_for("HEARTBEAT", lambda m: m.system_status == mavlink.MAV_STATE_CRITICAL
                 and m.custom_mode == 0, since=last_sent)


class ZenohPilot:
    """Another ground station's pilot on the bus (not the bridge): it arms, then holds a
    deflected surge stick at 50 Hz, so the controller is bound to its session."""

    def __init__(self, session: Session) -> None:
        self.pub = session.bus.publisher(PILOT_COMMAND)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        t0, seq = time.monotonic(), 0
        while not self.stop.wait(0.02):
            t = time.monotonic() - t0
            self.pub.put(PilotCommand(header=Header(source="pilot", seq=seq, stamp_s=t),
                                      arm=t < 0.3, surge_norm=0.0 if t < 0.6 else 0.5,
                                      mode_request=Mode.MANUAL if t < 0.3 else None))
            seq += 1

    def __enter__(self) -> ZenohPilot:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(timeout=2)


def test_a_force_disarm_stops_the_vehicle_another_pilot_holds(session: Session):
    """MAV_CMD_COMPONENT_ARM_DISARM(0, 21196) from the station is a stop: honoured although a
    pilot on the bus (not this station) holds the vehicle, acknowledged once the status shows
    it, and the other pilot's deflected stick does not move a motor after it."""
    gcs, sysid = session.gcs, session.sysid
    disarmed(session)
    with ZenohPilot(session):
        held = wait_status(session, lambda s: s.motors_live and s.pilot_session is not None,
                           timeout_s=10)
        with Sticks(session.arrivals, gcs, sysid):  # a flying station, its sticks ignored
            t = gcs.command(sysid, ARM, 0, 21196)
            assert gcs.ack(ARM, t).result == mavlink.MAV_RESULT_ACCEPTED
            stopped = wait_status(session, lambda s: not s.armed, timeout_s=2)
        assert stopped.stop and "mavlink" in stopped.stop, stopped.stop
        after = len(session.rec.get("motor_command"))
        _until("50 more motor commands",
               lambda: len(session.rec.get("motor_command")) >= after + 50)
        moving = [(m.header.stamp_s, m.armed, m.throttle_norm)
                  for m in session.rec.get("motor_command")[after:]
                  if m.armed or any(v != 0.0 for v in m.throttle_norm)]
        assert not moving, (stopped.header.stamp_s, moving[:5], len(moving))
        assert held.pilot_session is not None
    # the other pilot gone: its loss releases the vehicle for the tests after this one
    wait_status(session, lambda s: s.pilot_session is None or not s.armed, timeout_s=5)


def test_garbage_and_out_of_range_input_move_nothing_and_the_bridge_keeps_answering(
        session: Session):
    gcs, sysid = session.gcs, session.sysid
    disarmed(session)
    t = time.monotonic()
    other_before = _bridge_counter(session, "mavlink_other_target")
    gcs.conn.write(b"\xfd\x09garbage that is not MAVLink\x00\xff" * 20)
    for _ in range(10):
        gcs.manual(sysid, -32768, 0, 0, 0)  # outside [-1000, 1000]: refused, not clamped
        gcs.manual(sysid + 1, 1000, 0, 0, 0)  # another system's
    # The bridge reads its link in order: once its heartbeat counts the tenth message for the
    # other system (the last one sent), every refused one before it has been handled. Any
    # PilotCommand they caused would go out within one 50 Hz period, long before the bridge's
    # next heartbeat (1 Hz): when that one has arrived, "nothing published" is proved.
    handled = _wait_bridge_beat(
        session, lambda b: b.counters.get("mavlink_other_target", 0) >= other_before + 10)
    _wait_bridge_beat(session, lambda b: b.header.seq > handled.header.seq)
    # refused MANUAL_CONTROL does not count as input: what the bridge published meanwhile is the
    # centred keep-alive of a station that is alive (its heartbeats) but sends no valid sticks
    moved = [p for a, p in session.arrivals.get("pilot")
             if a >= t and p.header.source == "mavlink"
             and (p.surge_norm, p.sway_norm, p.heave_norm, p.yaw_norm, p.arm)
             != (0, 0, 0, 0, False)]
    assert not moved, moved[:3]
    t = time.monotonic()
    gcs.conn.mav.param_request_read_send(sysid, 1, b"FS_PILOT_T", -1)
    assert gcs.wait_for("PARAM_VALUE", since=t).param_value == pytest.approx(0.5)
