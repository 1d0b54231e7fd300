"""Real ground-station software against `blimp mavlink`: MAVProxy headless over UDP, typed at on a
pseudo-terminal as in a shell, and a TCP endpoint; each with its own bridge process on the
shared sim of this package's fixture."""

from __future__ import annotations

import contextlib
import os
import pty
import re
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

import pytest

from schemas.common import Mode
from tests.helpers.procs import BLIMP, env, free_port, spawn
from tests.helpers.vehicle_state import flying
from tests.mavlink.conftest import SYSID, VEHICLE, Session, Sticks, query_params, wait_status
from tests.mavlink.gcs import Gcs, mavlink, mavutil

pytestmark = [pytest.mark.zenoh, pytest.mark.slow, pytest.mark.timeout(120)]
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


def bridge_argv(session: Session, url: str) -> list[str]:
    connect = [a for e in session.zenoh_endpoints for a in ("--connect", e)]
    return [*BLIMP, "mavlink", "--vehicle", f"{VEHICLE}={SYSID}", "--mavlink", url, *connect]


class Console:
    """A line-oriented program on a pseudo-terminal, as a person runs it in a shell: its stdin,
    stdout and stderr are the pty's slave end (so it sees a terminal, not pipes), the test types
    into the master end and a thread collects what it prints, line by line (ANSI control
    sequences and carriage returns stripped)."""

    _CONTROL = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Za-z0-9]|\r")

    def __init__(self, argv: list[str], cwd: Path) -> None:
        self.master, slave = pty.openpty()
        attrs = termios.tcgetattr(slave)
        attrs[3] &= ~termios.ECHO  # the typed commands are not printed back as output
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        try:
            self.proc = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=slave,
                                         cwd=cwd, env=env(), start_new_session=True)
        finally:
            os.close(slave)
        self.lines: list[str] = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        pending = b""
        while True:
            try:
                chunk = os.read(self.master, 4096)
            except OSError:  # EIO: the program closed the terminal (it exited)
                break
            if not chunk:
                break
            pending += chunk
            *complete, pending = pending.split(b"\n")
            for raw in complete:
                self.lines.append(self._CONTROL.sub("", raw.decode(errors="replace")).rstrip())
        if pending:
            self.lines.append(self._CONTROL.sub("", pending.decode(errors="replace")).rstrip())

    def send(self, line: str) -> int:
        mark = len(self.lines)
        os.write(self.master, (line + "\n").encode())
        return mark

    def wait_for(self, text: str, since: int = 0, timeout_s: float = 20.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in self.lines[since:]:
                if text in line:
                    return line
            time.sleep(0.05)
        raise AssertionError(f"{text!r} not printed within {timeout_s} s:\n" +
                             "\n".join(self.lines[-30:]))

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.proc.kill()
        self.proc.wait(timeout=5)
        # The reader ends on EIO once no process holds the terminal; the master is closed after
        # it, so its descriptor cannot be reused under a read still running.
        self.thread.join(timeout=5)
        with contextlib.suppress(OSError):
            os.close(self.master)


def test_mavproxy_sees_the_vehicle_lists_parameters_and_switches_mode(session: Session,
                                                                      tmp_path: Path):
    port = free_port()
    with spawn(*bridge_argv(session, f"udpout:127.0.0.1:{port}")):
        console = Console([str(MAVPROXY), f"--master=udpin:127.0.0.1:{port}",
                           f"--target-system={SYSID}", "--default-modules=link,param,mode,cmdlong",
                           f"--state-basedir={tmp_path}"], tmp_path)
        try:
            console.wait_for(f"Detected vehicle {SYSID}:1", timeout_s=40)
            received = console.wait_for("Received", timeout_s=30)  # "Received 33 parameters"
            count = int(received.split("Received")[1].split()[0])
            assert count >= 30
            mark = console.send("mode MANUAL")
            console.wait_for("DO_SET_MODE: ACCEPTED", mark)
            console.wait_for("MANUAL>", mark)
            pilots = [p for p in session.rec.get("pilot_command")
                      if p.header.source == "mavlink" and p.mode_request is Mode.MANUAL]
            assert pilots, "the mode request reached the bus"
            mark = console.send("param set PIT_KD 0.5")
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                if query_params(session)["balancing.kd_n_s_per_rad"] == pytest.approx(0.5):
                    break
                time.sleep(0.2)
            else:
                raise AssertionError("PIT_KD was not set on the controller")
            mark = console.send("param set PIT_KD 70")
            console.wait_for("Failed to set PIT_KD", mark)
            console.send("param set PIT_KD 0.45")
            console.send("mode 100")  # ASSIST has no Blimp name: its number
            console.wait_for("Mode(100)>", mark)
        finally:
            console.close()
    (tmp_path / "mavproxy.out").write_text("\n".join(console.lines))


def test_a_tcp_endpoint_serves_a_ground_station(session: Session):
    port = free_port()
    with spawn(*bridge_argv(session, f"tcpin:127.0.0.1:{port}")) as bridge:
        deadline = time.monotonic() + 40
        gcs = None
        while gcs is None:
            try:
                gcs = Gcs(f"tcp:127.0.0.1:{port}")
            except OSError:
                if time.monotonic() > deadline or bridge.poll() is not None:
                    raise
                time.sleep(0.5)
        try:
            gcs.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == SYSID, timeout_s=20)
            t = time.monotonic()
            gcs.conn.mav.param_request_read_send(SYSID, 1, b"FS_PILOT_T", -1)
            assert gcs.wait_for("PARAM_VALUE", since=t).param_value == pytest.approx(0.5)
        finally:
            gcs.close()



def test_the_copter_identity_for_qgc_joystick_names_modes_as_copter_and_centres_z_at_500(
        session: Session):
    port = free_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    try:
        with spawn(*bridge_argv(session, f"udpout:127.0.0.1:{port}"), "--identity", "copter"):
            beat = gcs.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == SYSID, timeout_s=40)
            assert (beat.type, beat.autopilot) == (mavlink.MAV_TYPE_QUADROTOR,
                                                   mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
            # QGC's throttle stick, centred
            with Sticks(session.arrivals, gcs, SYSID, axes=(0, 0, 500, 0)):
                t = gcs.command(SYSID, 176, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 1)  # ACRO
                assert gcs.ack(176, t).result == mavlink.MAV_RESULT_ACCEPTED
                t = gcs.command(SYSID, 400, 1)
                assert gcs.ack(400, t).result == mavlink.MAV_RESULT_ACCEPTED  # z=500: centred
                wait_status(session, lambda s: s.armed and flying(s, Mode.MANUAL))
                seen = gcs.wait_for("HEARTBEAT", lambda m: m.base_mode & 128, since=t)
                assert mavutil.mode_string_v10(seen) == "ACRO"  # what QGC calls MANUAL
                t = gcs.command(SYSID, 400, 0)
                assert gcs.ack(400, t).result == mavlink.MAV_RESULT_ACCEPTED
            wait_status(session, lambda s: not s.armed)
    finally:
        gcs.close()


def test_a_second_station_takes_over_only_with_centred_sticks_and_it_is_announced(
        session: Session):
    """Two stations behind one address (as a MAVProxy router forwards them): 255 flies, goes
    quiet; 254's deflected stick is refused with the reason, its centred one takes over."""
    port = free_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    try:
        with spawn(*bridge_argv(session, f"udpout:127.0.0.1:{port}")):
            gcs.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == SYSID, timeout_s=40)
            t = time.monotonic()
            with Sticks(session.arrivals, gcs, SYSID, axes=(300, 0, 0, 0)):  # station 255 flies
                wait_for_pilot(session, t, lambda p: p.surge_norm > 0.2)
            gcs.conn.mav.srcSystem = 254  # station 254, from the same router
            t = time.monotonic()
            gcs.manual(SYSID, 600, 0, 0, 0)  # (sent while 255's input may still be fresh)
            deadline = time.monotonic() + 10
            while not gcs.get("STATUSTEXT", t) or "centre sticks to take over" not in \
                    gcs.get("STATUSTEXT", t)[-1].text:
                assert time.monotonic() < deadline, gcs.get("STATUSTEXT", t)
                gcs.manual(SYSID, 600, 0, 0, 0)
                time.sleep(0.05)
            assert "station 254: centre sticks to take over from 255" in \
                gcs.get("STATUSTEXT", t)[-1].text
            t = time.monotonic()
            with Sticks(session.arrivals, gcs, SYSID, axes=(0, 0, 0, 0)):
                gcs.wait_for("STATUSTEXT", lambda m: m.text == "station 254 took over from "
                             "station 255", since=t, timeout_s=10)
                sticks_from = time.monotonic()
            gcs.manual(SYSID, -400, 0, 0, 0)
            wait_for_pilot(session, sticks_from, lambda p: p.surge_norm < -0.2)
    finally:
        gcs.close()


def wait_for_pilot(session: Session, since: float, predicate, timeout_s: float = 10.0):  # noqa: ANN001, ANN201
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for a, p in session.arrivals.get("pilot"):
            if a >= since and p.header.source == "mavlink" and predicate(p):
                return p
        time.sleep(0.02)
    raise AssertionError("no matching PilotCommand")
