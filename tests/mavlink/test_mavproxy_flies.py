"""MAVProxy itself flies the sim through `blimp mavlink`: `rc` overrides (ArduPilot's channel
conventions), `arm throttle` with no stick stream (its heartbeats hold centred sticks), `mode`,
`param` on the bridge's own parameters, its fence and arm modules raising no false alarm, the
station's loss as the only lost pilot; then MAVLink 2 signing set up with MAVProxy's own
`signing setup`. Each test has its own bridge process on the package's shared sim."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from schemas.common import FailsafeState, Mode
from schemas.topics import HEARTBEAT
from tests.helpers.procs import free_port, spawn
from tests.mavlink.conftest import SYSID, Session, wait_status
from tests.mavlink.test_ground_stations import MAVPROXY, Console, bridge_argv

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(150)]
MODULES = "link,param,mode,cmdlong,rc,arm,fence,signing"


def mavproxy(port: int, tmp_path: Path) -> Console:
    return Console([str(MAVPROXY), f"--master=udpin:127.0.0.1:{port}",
                    f"--target-system={SYSID}", f"--default-modules={MODULES}",
                    f"--state-basedir={tmp_path}"], tmp_path)


def pilots_since(session: Session, t: float) -> list:
    return [p for a, p in session.arrivals.get("pilot") if a >= t and p.header.source == "mavlink"]


def wait_pilot(session: Session, since: float, predicate, timeout_s: float = 5.0):  # noqa: ANN001, ANN201
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for p in pilots_since(session, since):
            if predicate(p):
                return p
        time.sleep(0.02)
    raise AssertionError(f"no matching PilotCommand within {timeout_s} s; last "
                         f"{pilots_since(session, since)[-1:]}")


def wait_truth(session: Session, stamp_s: float, timeout_s: float = 10.0):  # noqa: ANN201
    """The first sim truth at or after `stamp_s` (sim time): waits on the sim, not the host."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = [m for m in session.rec.get("sim_truth")[-400:] if m.header.stamp_s >= stamp_s]
        if found:
            return found[0]
        time.sleep(0.02)
    raise AssertionError(f"no sim truth at {stamp_s} s within {timeout_s} s")


def test_mavproxy_arms_flies_with_rc_and_its_loss_is_the_only_lost_pilot(session: Session,
                                                                         tmp_path: Path):
    port = free_port()
    with spawn(*bridge_argv(session, f"udpout:127.0.0.1:{port}")):
        console = mavproxy(port, tmp_path)
        try:
            console.wait_for(f"Detected vehicle {SYSID}:1", timeout_s=40)
            console.wait_for("Received", timeout_s=30)  # the parameter list
            mark = console.send("param show RCMAP_THROTTLE")
            console.wait_for("RCMAP_THROTTLE", mark)
            mark = console.send("mode MANUAL")
            console.wait_for("MANUAL>", mark)
            # `arm throttle` and no stick stream: MAVProxy's heartbeats hold centred sticks
            mark = console.send("arm throttle")
            console.wait_for("ACCEPTED", mark)
            armed = wait_status(session, lambda s: s.motors_live and s.flight_mode is Mode.MANUAL)
            held_from = time.monotonic()
            # four pilot timeouts (0.5 s) of controller steps: a lost pilot would show in them
            wait_status(session, lambda s: s.header.stamp_s >= armed.header.stamp_s + 2.0)
            statuses = [s for s in session.rec.get("controller_status")
                        if s.header.stamp_s >= armed.header.stamp_s]
            assert statuses and all(s.failsafe is FailsafeState.OK and s.armed
                                    for s in statuses), statuses[-1]
            held = pilots_since(session, held_from)
            assert held and all(p.surge_norm == p.yaw_norm == p.heave_norm == 0 for p in held)
            # rc: channel 2 (pitch) below trim is forward, as ArduPilot reads a pitch stick
            start = session.rec.get("sim_truth")[-1]
            t = time.monotonic()
            console.send("rc 2 1200")
            wait_pilot(session, t, lambda p: p.surge_norm > 0.5)
            ahead = wait_truth(session, start.header.stamp_s + 3.0)
            console.send("rc 2 1500")
            t = time.monotonic()
            console.send("rc 4 1800")  # yaw right
            wait_pilot(session, t, lambda p: p.yaw_norm > 0.5)
            turning = wait_truth(session, session.rec.get("sim_truth")[-1].header.stamp_s + 1.5)
            t = time.monotonic()
            console.send("rc 4 0")  # released: reads trim
            wait_pilot(session, t, lambda p: p.yaw_norm == 0.0)
            heading = start.yaw_rad
            dx = ahead.position_m[0] - start.position_m[0]
            dy = ahead.position_m[1] - start.position_m[1]
            assert dx * math.cos(heading) + dy * math.sin(heading) > 0.05
            assert turning.rate_body_rad_s[2] > 0.05
            # MAVProxy stops: no heartbeats, no override; FS_GCS_TIMEOUT (3 s), then the
            # controller's own pilot timeout fires
            console.close()
            gone = time.monotonic()
            lost = wait_status(session, lambda s: s.failsafe is FailsafeState.PILOT_LOST,
                               timeout_s=10)
            assert lost is not None
            print(f"MAVProxy killed -> PILOT_LOST after {time.monotonic() - gone:.2f} s")
        finally:
            console.close()
    text = "\n".join(console.lines)
    (tmp_path / "mavproxy.out").write_text(text)
    assert "fence breach" not in text and "Arming checks disabled" not in text, text[-2000:]
    assert "UNSUPPORTED" not in text, text[-2000:]  # GET_HOME_POSITION and friends answered


def test_signing_set_up_with_mavproxy_and_unsigned_commands_refused(session: Session,
                                                                     tmp_path: Path):
    key = tmp_path / "signing.key"
    key.write_text("blimp-test-passphrase\n")
    port = free_port()
    with spawn(*bridge_argv(session, f"udpout:127.0.0.1:{port}"), "--signing-key", str(key)):
        console = mavproxy(port, tmp_path)
        try:
            console.wait_for(f"Detected vehicle {SYSID}:1", timeout_s=40)  # its beats: signed
            t = time.monotonic()
            unsigned = console.send("mode VELOCITY")  # unsigned: refused and counted
            deadline = time.monotonic() + 20
            while not [h for h in session.rec.get(HEARTBEAT.name)
                       if h.service == "mavlink" and h.counters.get("unsigned_refused", 0) > 0]:
                assert time.monotonic() < deadline, "the bridge counted no unsigned message"
                time.sleep(0.05)
            mark = console.send("signing setup blimp-test-passphrase")
            console.wait_for("Setup signing key", mark)
            mark = console.send("mode MANUAL")
            console.wait_for("ACCEPTED", mark)
            # one socket, handled in order: the signed MANUAL was answered, so the unsigned
            # VELOCITY before it was read and refused
            assert not [p for p in pilots_since(session, t) if p.mode_request is Mode.CONTINUOUS]
            assert not [line for line in console.lines[unsigned:mark] if "ACCEPTED" in line]
            mark = console.send("param fetch")
            console.wait_for("Received", mark, timeout_s=30)
        finally:
            console.close()
    (tmp_path / "mavproxy.out").write_text("\n".join(console.lines))


@pytest.mark.parametrize("identity", ["copter", "blimp"])
def test_arming_with_the_throttle_down_is_the_copter_identitys_habit_only(
        session: Session, tmp_path: Path, identity: str):
    # A previous test's lost station leaves the vehicle armed in failsafe (motors neutral)
    # until failsafe_disarm_s: start from the disarmed vehicle an arm request is meant for.
    wait_status(session, lambda s: not s.armed, timeout_s=15)
    port = free_port()
    with spawn(*bridge_argv(session, f"udpout:127.0.0.1:{port}"), "--identity", identity):
        console = mavproxy(port, tmp_path)
        try:
            console.wait_for(f"Detected vehicle {SYSID}:1", timeout_s=40)
            console.wait_for("Received", timeout_s=30)
            t = time.monotonic()
            console.send("rc 3 1100")  # throttle stick down
            wait_pilot(session, t, lambda p: p.heave_norm < -0.9)
            mark = console.send("arm throttle")
            if identity == "blimp":
                console.wait_for("throttle down (centre is neutral)", mark)
                console.wait_for("DENIED", mark)
                return
            console.wait_for("ACCEPTED", mark)
            console.wait_for("heave neutral until it is centred", mark)
            armed = wait_status(session, lambda s: s.armed)
            t = time.monotonic()
            wait_status(session, lambda s: s.header.stamp_s >= armed.header.stamp_s + 0.5)
            assert all(p.heave_norm == 0.0 for p in pilots_since(session, t))  # caught
            mark = console.send("rc 3 1500")
            console.wait_for("heave follows the stick", mark)
            t = time.monotonic()
            console.send("rc 3 1700")
            wait_pilot(session, t, lambda p: p.heave_norm > 0.3)
            console.send("rc 3 1500")
            mark = console.send("disarm")
            console.wait_for("ACCEPTED", mark)
            wait_status(session, lambda s: not s.armed)
        finally:
            console.close()
            (tmp_path / "mavproxy.out").write_text("\n".join(console.lines))
