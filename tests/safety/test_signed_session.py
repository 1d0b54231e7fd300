"""`blimp sim --secure` over real processes: reachable by the CLI with each role's credentials
(the session file names the router's TLS endpoint, each role's client config and the keys),
and the attacks of "sources are declared, not proven" refused and counted.

The attackers hold a certificate the router admits (ground: may put pilot commands and ask
parameter queries) but not the ground role's signing key: an unsigned takeover, a takeover
signed with the read-only telemetry key, a parameter set with no signature and with another
deployment's key. Each is counted in the controller's heartbeat by kind; none is obeyed.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from schemas.common import Header
from schemas.pilot import PilotCommand
from schemas.stop import StopAction, StopCommand
from schemas.topics import CONTROLLER_PARAMS, CONTROLLER_STATUS, HEARTBEAT, PILOT_COMMAND, STOP
from services.common.bus import ZenohBus
from services.common.bus_signing import BusSigning
from services.common.keys import init_keys, load_keys
from services.common.zenoh_config import ZenohSettings, build_config
from tests.helpers.procs import BLIMP, env, free_port
from tests.mavlink.gcs import Gcs, mavlink

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
VID = "signed1"
FORGED = 100  # forged takeovers of each kind


def _wait(predicate, timeout_s: float, what: str, proc=None):
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: the sim exited {proc.returncode}: "
                                 f"{proc.stdout.read()[-2000:]}")
        assert time.monotonic() < deadline, f"{what} not within {timeout_s} s"
        time.sleep(0.1)


def _session_env(runtime: Path, keys: str | None = None) -> dict[str, str]:
    """A CLI user's environment: the sim's runtime folder, and no keys but `keys` (the session
    file names the sim's own)."""
    environ = {**env(), "BLIMP_RUNTIME_DIR": str(runtime)}
    environ.pop("BLIMP_KEYS", None)
    if keys is not None:
        environ["BLIMP_KEYS"] = keys
    return environ


def _blimp(cwd: Path, runtime: Path, *args: str, keys: str | None = None,
           timeout_s: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*BLIMP, *args], capture_output=True, text=True, timeout=timeout_s,
                          cwd=cwd, env=_session_env(runtime, keys), stdin=subprocess.DEVNULL)


def _bridge_reads_the_secure_vehicle(cwd: Path, runtime: Path) -> None:
    port = free_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}")
    bridge = subprocess.Popen(
        [*BLIMP, "mavlink", "--vehicle", f"{VID}=5", "--mavlink", f"udpout:127.0.0.1:{port}"],
        cwd=cwd, env=_session_env(runtime), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        try:
            gcs.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == 5
                         and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s=60)
            t = time.monotonic()
            gcs.conn.mav.param_request_read_send(5, 1, b"WIN_T", -1)
            assert gcs.wait_for("PARAM_VALUE", since=t, timeout_s=10).param_value == \
                pytest.approx(0.2)
        except AssertionError:
            bridge.kill()
            raise AssertionError(bridge.communicate(timeout=10)[0][-3000:]) from None
    finally:
        gcs.close()
        if bridge.poll() is None:
            bridge.terminate()
            try:
                bridge.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                bridge.kill()
                bridge.communicate(timeout=10)


class Watch:
    """The controller's heartbeat counters and status, seen with the telemetry certificate."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.counters: dict[str, int] = {}
        self.max_throttle = 0.0
        self.armed = False
        self.armed_now = False

    def beat(self, message, key: str) -> None:
        if key.endswith("/controller"):
            with self.lock:
                self.counters = dict(message.counters)

    def status(self, message, _key: str) -> None:
        with self.lock:
            self.armed = self.armed or message.armed
            self.armed_now = message.armed
            self.max_throttle = max(self.max_throttle, *message.throttle_norm)


@pytest.mark.timeout(240)
def test_a_secure_sim_is_reachable_and_unsigned_or_wrongly_signed_commands_are_refused(tmp_path):
    runtime = tmp_path / "rt"
    sim_env = {**os.environ, "BLIMP_RUNTIME_DIR": str(runtime)}
    sim_env.pop("BLIMP_KEYS", None)
    hold = tmp_path / "hold.txt"
    hold.write_text("0.0 0 0 0 0 arm\n1.0 0.3 0 0 0\n300.0 end\n")
    argv = [*BLIMP, "sim", "--secure", "--duration", "150", "--no-telemetry", "--vehicle-id",
            VID, "--pilot", f"script:{hold}"]
    proc = subprocess.Popen(argv, cwd=tmp_path, env={**sim_env, "PYTHONUNBUFFERED": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, stdin=subprocess.DEVNULL)
    try:
        session_file = runtime / f"{VID}.json"
        _wait(session_file.is_file, 60, "the session file", proc)
        info = json.loads(session_file.read_text())
        assert info["endpoints"][0].startswith("tls/127.0.0.1:"), info
        configs = info["zenoh_configs"]
        keys_dir = info["keys_dir"]

        watch = Watch()
        keys = load_keys(Path(keys_dir))
        with ZenohBus(build_config(ZenohSettings(config_file=Path(configs["telemetry"]))),
                      VID) as observer, \
                ZenohBus(build_config(ZenohSettings(config_file=Path(configs["ground"]))),
                         VID) as attacker:
            observer.subscribe(HEARTBEAT, watch.beat)
            observer.subscribe(CONTROLLER_STATUS, watch.status)
            _wait(lambda: watch.armed and watch.counters, 60, "an armed flight seen", proc)
            # The CLI attaches with the right role's credentials, no flags.
            got = _blimp(tmp_path, runtime, "param", "get", "--vehicle-id", VID)
            assert got.returncode == 0, got.stderr[-1500:]
            assert "window.balancing_s" in json.loads(got.stdout)
            changed = _blimp(tmp_path, runtime, "param", "set", "--vehicle-id", VID,
                             "balancing_s=0.12", "stabilising_s=0.08")
            assert changed.returncode == 0, changed.stderr[-1500:]
            assert json.loads(changed.stdout)["window.balancing_s"] == 0.12
            rrd = tmp_path / "second.rrd"
            tele = _blimp(tmp_path, runtime, "telemetry", "--vehicle", VID, "--save", str(rrd),
                          "--set", "duration_s=4", timeout_s=90)
            assert tele.returncode == 0, tele.stderr[-1500:]
            assert rrd.stat().st_size > 10_000, "the second telemetry recorded the flight"

            # A second pilot attaches with the ground certificate and key: its signed commands
            # reach the controller and are verified, then ignored as another session's.
            short = tmp_path / "short.txt"
            short.write_text("0.0 0 0 0 0\n2.0 end\n")
            second = _blimp(tmp_path, runtime, "pilot", "--vehicle-id", VID, "--input",
                            f"script:{short}", "--set", "exit_when_done=true", timeout_s=90)
            assert second.returncode == 0, second.stderr[-1500:]
            assert "signed with the ground key" in second.stderr, second.stderr[-1500:]
            _wait(lambda: watch.counters.get("pilot_foreign", 0) > 0, 20,
                  "the second pilot's commands counted as another session's", proc)

            # The MAVLink bridge attaches too, no flags: the armed vehicle's heartbeat, and a
            # parameter read (a query the controller answers only when signed with the ground
            # key).
            _bridge_reads_the_secure_vehicle(tmp_path, runtime)

            # A parameter set with another deployment's ground key, and with none at all.
            other = tmp_path / "other-keys"
            init_keys(other)
            foreign = _blimp(tmp_path, runtime, "param", "set", "--vehicle-id", VID,
                             "safety.pilot_timeout_s=5", keys=str(other))
            assert foreign.returncode != 0 and "unknown_key" in foreign.stderr, foreign.stderr

            [reply] = attacker.query(CONTROLLER_PARAMS.key(VID), json.dumps(
                {"op": "set", "source": "ground",
                 "values": {"safety.pilot_timeout_s": 5.0}}).encode(), timeout_s=5)
            assert json.loads(reply)["error"].startswith("unsigned"), reply
            # Takeovers with the ground certificate: unsigned, then signed with telemetry's key.
            telemetry_signing = BusSigning(keys["telemetry"], keys)
            key = PILOT_COMMAND.key(VID)
            for i in range(2 * FORGED):
                takeover = PilotCommand(
                    header=Header(source="pilot", seq=10**6 + i, stamp_s=time.monotonic()),
                    takeover=True, arm=True, heave_norm=0.0)
                payload = takeover.model_dump_json().encode()
                signature = (None if i < FORGED
                             else telemetry_signing.sign(PILOT_COMMAND, key, payload))
                attacker.put_raw(key, payload, signature)
                time.sleep(0.02)  # paced: a flood is the mailbox's business, not this test's

            def refused_all() -> dict[str, int] | None:
                with watch.lock:
                    c = dict(watch.counters)
                done = (c.get("pilot_command.rejected.unsigned", 0)
                        + c.get("pilot_command.rejected.wrong_role", 0)
                        + c.get("pilot_command.overwritten", 0)) >= 2 * FORGED
                return c if done else None

            counters = _wait(refused_all, 30, "every forged takeover counted", proc)

            # A stop with the ground certificate and no key is refused and counted; the
            # `blimp stop` tool, signed with the ground key from the session, is obeyed.
            forged_stop = StopCommand(
                header=Header(source="stop", seq=1, stamp_s=time.monotonic()),
                action=StopAction.DISARM, reason="forged")
            attacker.put_raw(STOP.key(VID), forged_stop.model_dump_json().encode(), None)
            _wait(lambda: watch.counters.get("stop.rejected.unsigned", 0) >= 1, 20,
                  "the unsigned stop counted", proc)
            assert watch.armed_now, "an unsigned stop disarmed the vehicle"
            stopped = _blimp(tmp_path, runtime, "stop", "--vehicle-id", VID,
                             "--reason", "signed-test")
            assert stopped.returncode == 0, stopped.stderr[-1500:]
            _wait(lambda: not watch.armed_now, 10, "disarmed by the signed stop", proc)
        foreign_param = counters.get("controller_params.rejected.unknown_key", 0)
        sys.stderr.write(
            f"\n[signed sim] forged takeovers: {FORGED} unsigned -> "
            f"{counters.get('pilot_command.rejected.unsigned', 0)} refused `unsigned`; "
            f"{FORGED} signed with the telemetry key -> "
            f"{counters.get('pilot_command.rejected.wrong_role', 0)} refused `wrong_role`; "
            f"takeovers obeyed {counters.get('pilot_takeovers', 0)}; parameter sets: unsigned "
            f"{counters.get('controller_params.rejected.unsigned', 0)}, another deployment's "
            f"key {foreign_param}, obeyed {counters.get('param_sets', 0) - 1} (1 legitimate); "
            f"load {os.getloadavg()[0]:.1f}\n")
        assert counters.get("pilot_takeovers", 0) == 0, counters
        assert counters.get("pilot_command.rejected.unsigned", 0) >= 1, counters
        assert counters.get("pilot_command.rejected.wrong_role", 0) >= 1, counters
        assert counters.get("controller_params.rejected.unsigned", 0) == 1, counters
        assert foreign_param == 1, counters
        assert counters.get("param_sets", 0) == 1, counters  # only the legitimate one
        params = _blimp(tmp_path, runtime, "param", "get", "--vehicle-id", VID)
        assert json.loads(params.stdout)["safety.pilot_timeout_s"] == 0.5
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 15)
        out = proc.communicate(timeout=30)[0]
    assert re.search(r"commands signed \(role keys in", out), out[-2000:]
