"""The SBC topology over a real (virtual) radio link, and the ground link cut mid-flight.

The "SBC" is a network namespace joined to the host (the "ground station") by a veth pair, the
stand-in for the radio link. The link is the secure default: a fresh CA, certificates and role
keys (deploy/certs/make-certs.sh, `blimp keys init`), the ground router on router-mtls.json5
(mutual TLS, per-role access control), the onboard router on vehicle-router.json5 (mutual TLS
with the vehicle's certificate, the veth's name for the radio interface), every command signed.
On the SBC: the onboard router, the sim driver and the controller as its clients on loopback
(deploy/zenoh/vehicle-onboard.json5), and a probe that records, onboard, when each IMU sample,
motor command and status arrives. On the ground: the ground router, the scripted pilot (the
ground certificate and key), and a watcher with the telemetry certificate.

Shown: the controller arms from the ground pilot's signed commands; the ground sees status,
truth and heartbeats but never an IMU sample or a motor command (they stay onboard); a stranger
on the radio network gets no command accepted: with no certificate it cannot connect (TLS nor
plain TCP), with the telemetry certificate its takeovers are not routed, with the ground
certificate but not the ground key its unsigned takeovers reach the controller and are refused
and counted; then the radio link is cut (`ip link set ... down` on the SBC side) and, measured
onboard, the IMU -> motor loop keeps its rate and the controller enters the pilot-loss
failsafe 0.5 s after the last pilot command. Needs root (network namespaces); skips with the
reason otherwise.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import threading
import time
from contextlib import ExitStack, contextmanager, suppress
from pathlib import Path

import pytest

from tests.helpers.procs import REPO, spawn, wait_listening

pytestmark = [pytest.mark.slow, pytest.mark.zenoh]

PILOT_TIMEOUT_S = 0.5  # the controller's default pilot timeout (README, Flight modes)
WINDOW_S = 3.0  # loop rate measured over this long before and after the cut


def _ip(*args: str, ns: str | None = None) -> subprocess.CompletedProcess[str]:
    argv = ["ip", *(["netns", "exec", ns, "ip"] if ns else []), *args]
    return subprocess.run(argv, capture_output=True, text=True, timeout=20)


@contextmanager
def radio_link():
    """A network namespace (the SBC) and a veth pair (the radio link) to the host (ground)."""
    tag = f"{os.getpid() % 10000}"
    ns, ground_if, sbc_if = f"blimpsbc{tag}", f"bgnd{tag}", f"bsbc{tag}"
    subnet = random.randint(16, 250)
    ground_ip, sbc_ip = f"10.213.{subnet}.1", f"10.213.{subnet}.2"
    made = _ip("netns", "add", ns)
    if made.returncode != 0:
        pytest.skip(f"cannot make a network namespace here (needs root): {made.stderr.strip()}")
    try:
        steps = [
            _ip("link", "add", ground_if, "type", "veth", "peer", "name", sbc_if),
            _ip("link", "set", sbc_if, "netns", ns),
            _ip("addr", "add", f"{ground_ip}/24", "dev", ground_if),
            _ip("link", "set", ground_if, "up"),
            _ip("addr", "add", f"{sbc_ip}/24", "dev", sbc_if, ns=ns),
            _ip("link", "set", sbc_if, "up", ns=ns),
            _ip("link", "set", "lo", "up", ns=ns),
        ]
        failed = [s for s in steps if s.returncode != 0]
        if failed:
            pytest.skip(f"cannot set up the veth link: {failed[0].stderr.strip()}")
        yield ns, sbc_if, ground_ip
    finally:
        _ip("link", "del", ground_if)
        _ip("netns", "del", ns)


def _free_port_on(host: str) -> int:
    import socket

    with socket.socket() as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


def _certs_paths(text: str, certs: Path) -> str:
    assert '"deploy/certs/' in text
    return text.replace('"deploy/certs/', json.dumps(str(certs))[:-1] + "/")


def _onboard_router_config(tmp: Path, sbc_if: str, ground_endpoint: str, port: int,
                           certs: Path) -> Path:
    text = (REPO / "deploy" / "zenoh" / "vehicle-router.json5").read_text()
    assert '"wlan0"' in text and "tls/192.168.4.1:7447" in text and "127.0.0.1:7448" in text
    assert "enable_mtls: true" in text  # the shipped default is the secure link
    text = (_certs_paths(text, certs).replace('"wlan0"', json.dumps(sbc_if))
            .replace("tls/192.168.4.1:7447", ground_endpoint)
            .replace("127.0.0.1:7448", f"127.0.0.1:{port}"))
    path = tmp / "vehicle-router.json5"
    path.write_text(text)
    return path


def _ground_config(tmp: Path, template: str, certs: Path, ground_endpoint: str) -> Path:
    text = _certs_paths((REPO / "deploy" / "zenoh" / template).read_text(), certs)
    text = text.replace("tls/192.168.4.1:7447", ground_endpoint)
    path = tmp / template
    path.write_text(text)
    return path


def _onboard_client_config(tmp: Path, port: int) -> Path:
    text = (REPO / "deploy" / "zenoh" / "vehicle-onboard.json5").read_text()
    assert "tcp/127.0.0.1:7448" in text
    path = tmp / "vehicle-onboard.json5"
    path.write_text(text.replace("tcp/127.0.0.1:7448", f"tcp/127.0.0.1:{port}"))
    return path


class GroundWatcher:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.suffixes: dict[str, int] = {}
        self.armed = False
        self.controller_counters: dict[str, int] = {}

    def on_sample(self, sample) -> None:
        key = str(sample.key_expr)
        suffix = "/".join(key.split("/")[2:])
        payload = sample.payload.to_bytes()
        with self.lock:
            self.suffixes[suffix] = self.suffixes.get(suffix, 0) + 1
            if suffix == "controller/status" and b'"arming":"armed"' in payload:
                self.armed = True
            if suffix == "health/controller":
                self.controller_counters = json.loads(payload)["counters"]

    def counters(self) -> dict[str, int]:
        with self.lock:
            return dict(self.controller_counters)

    def heartbeats(self) -> int:
        with self.lock:
            return self.suffixes.get("health/controller", 0)


def _refused_at_open(config) -> bool:
    import zenoh

    try:
        with zenoh.open(config):
            return False
    except Exception as exc:  # zenoh raises ZError (not exported as a class)
        return type(exc).__name__ == "ZError"


def _client_config(path: Path | None, endpoint: str):
    import zenoh

    config = zenoh.Config.from_file(str(path)) if path is not None else zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("connect/timeout_ms", "3000")
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


FORGED = 100


def _forge_takeovers(session, vehicle: str) -> None:
    """A stranger's takeovers with the sticks centred and arm set (what took a vehicle over
    before commands were signed), unsigned, paced at 50 Hz like a pilot."""
    from schemas.common import Header
    from schemas.pilot import PilotCommand
    from schemas.topics import PILOT_COMMAND

    publisher = session.declare_publisher(PILOT_COMMAND.key(vehicle))
    for i in range(FORGED):
        forged = PilotCommand(header=Header(source="pilot", seq=10**6 + i,
                                            stamp_s=time.monotonic()), takeover=True, arm=True)
        publisher.put(forged.model_dump_json().encode())
        time.sleep(0.02)  # paced: a pilot's 50 Hz


@pytest.mark.timeout(240)
def test_ground_link_cut_keeps_the_onboard_loop_and_fires_the_failsafe(tmp_path, monkeypatch):
    import zenoh

    from services.common.keys import KEYS_ENV, init_keys
    from services.secure import make_certs

    vehicle = "sbc1"
    with radio_link() as (ns, sbc_if, ground_ip), ExitStack() as stack:
        ground_port = _free_port_on(ground_ip)
        ground_endpoint = f"tls/{ground_ip}:{ground_port}"
        certs, keys = tmp_path / "certs", tmp_path / "keys"
        make_certs(certs, ground_ip)  # the router's certificate names the address the SBC dials
        init_keys(keys)
        monkeypatch.setenv(KEYS_ENV, str(keys))  # every service signs and checks commands
        onboard_port = 17000 + random.randint(0, 2000)  # in the SBC's own namespace: all free
        router_cfg = _onboard_router_config(tmp_path, sbc_if, ground_endpoint, onboard_port,
                                            certs)
        client_cfg = _onboard_client_config(tmp_path, onboard_port)
        ground_router_cfg = _ground_config(tmp_path, "router-mtls.json5", certs,
                                           ground_endpoint)
        pilot_cfg = _ground_config(tmp_path, "client-mtls-ground.json5", certs, ground_endpoint)
        watcher_cfg = _ground_config(tmp_path, "client-mtls-telemetry.json5", certs,
                                     ground_endpoint)
        maneuver = tmp_path / "hold.txt"
        maneuver.write_text("0.0 0 0 0 0 arm\n1.0 0.3 0 0 0\n120.0 end\n")
        py = sys.executable
        netns = ["ip", "netns", "exec", ns]

        ground_router = stack.enter_context(spawn(
            py, "-m", "services.cli", "router", "--zenoh-config", str(ground_router_cfg),
            "--listen", ground_endpoint))
        procs = {"ground router": ground_router}
        procs["onboard router"] = stack.enter_context(spawn(
            *netns, py, "-m", "services.cli", "router", "--vehicle-id", vehicle,
            "--zenoh-config", str(router_cfg)))
        procs["driver"] = stack.enter_context(spawn(
            *netns, py, "-m", "services.cli", "driver", "--vehicle-id", vehicle,
            "--zenoh-config", str(client_cfg), "--backend", "sim"))
        procs["controller"] = stack.enter_context(spawn(
            *netns, py, "-m", "services.cli", "controller", "--vehicle-id", vehicle,
            "--zenoh-config", str(client_cfg), "--flight-mode", "assist"))
        probe_out = tmp_path / "onboard.jsonl"
        probe_s = 40.0
        procs["probe"] = stack.enter_context(spawn(
            *netns, py, "-m", "tests.deploy.onboard_probe", f"tcp/127.0.0.1:{onboard_port}",
            vehicle, str(probe_s), str(probe_out)))
        probe_started = time.monotonic()
        # The pilot is a zenoh client with flags only, which (zenoh's client default) gives up if
        # the router is not listening yet: start it after the ground router listens, as a person
        # starting the ground station would (a loaded machine once lost that race).
        wait_listening(ground_port, ground_ip, ground_router)
        procs["pilot"] = stack.enter_context(spawn(
            py, "-m", "services.cli", "pilot", "--vehicle-id", vehicle, "--zenoh-config",
            str(pilot_cfg), "--input", f"script:{maneuver}", "--set", "wait_for_vehicle=true"))

        watcher = GroundWatcher()
        session = stack.enter_context(zenoh.open(_client_config(watcher_cfg, ground_endpoint)))
        # One subscriber per key: the router's access control refuses a subscription wider
        # than the role's rules (blimp/**) as a whole. The IMU and motor keys are allowed to
        # telemetry, so their absence below is the onboard rule's doing.
        for suffix in ("controller/status", "sim/truth", "health/*", "imu", "motors/command"):
            session.declare_subscriber(f"blimp/{vehicle}/{suffix}", watcher.on_sample)

        exits: dict[str, str] = {}

        def dead() -> str | None:
            for name, proc in procs.items():
                if name not in exits and name != "probe" and proc.poll() is not None:
                    exits[name] = f"{name} exited {proc.returncode}: {proc.stdout.read()[-1500:]}"
            return next(iter(exits.values()), None)

        deadline = time.monotonic() + 60
        while not watcher.armed:
            assert dead() is None, dead()
            assert time.monotonic() < deadline, f"never armed; ground saw {watcher.suffixes}"
            time.sleep(0.1)
        # A stranger on the radio network. No certificate: no session at all, TLS or plain TCP.
        no_cert = _refused_at_open(_client_config(None, ground_endpoint))
        plain = _refused_at_open(_client_config(None, f"tcp/{ground_ip}:{ground_port}"))
        before = watcher.counters()
        # The telemetry certificate: its puts are not routed (the ground router's ACL).
        with zenoh.open(_client_config(watcher_cfg, ground_endpoint)) as stranger:
            _forge_takeovers(stranger, vehicle)
        # The ground certificate without the ground key: routed, refused by the controller.
        with zenoh.open(_client_config(pilot_cfg, ground_endpoint)) as stranger:
            _forge_takeovers(stranger, vehicle)
        deadline = time.monotonic() + 20

        def refused_so_far() -> int:
            c = watcher.counters()
            return (c.get("pilot_command.rejected.unsigned", 0)
                    + c.get("pilot_command.overwritten", 0)
                    - before.get("pilot_command.rejected.unsigned", 0)
                    - before.get("pilot_command.overwritten", 0))

        while refused_so_far() < FORGED:
            assert dead() is None, dead()
            assert time.monotonic() < deadline, (before, watcher.counters())
            time.sleep(0.1)
        # Two more controller heartbeats (the first may have been on its way already): a late
        # takeover would be counted by then.
        beats = watcher.heartbeats()
        while watcher.heartbeats() < beats + 2:
            assert dead() is None, dead()
            assert time.monotonic() < deadline + 10, "no controller heartbeat for 10 s"
            time.sleep(0.05)
        after = watcher.counters()
        assert dead() is None, dead()
        # The measurement window before the cut (the probe's loop rate over WINDOW_S): a span
        # the test measures over, not a wait for something to happen.
        time.sleep(WINDOW_S + 1.0)
        with watcher.lock:
            seen_before_cut = dict(watcher.suffixes)
        cut_s = time.monotonic()
        cut = _ip("link", "set", sbc_if, "down", ns=ns)
        assert cut.returncode == 0, cut.stderr
        time.sleep(WINDOW_S + 1.0)  # the fault itself: the link down for the window after it
        assert dead() is None, dead()
        remaining = probe_s - (time.monotonic() - probe_started) + 10
        procs["probe"].wait(timeout=max(remaining, 5))
        with suppress(Exception):
            session.close()

    unsigned = (after.get("pilot_command.rejected.unsigned", 0)
                - before.get("pilot_command.rejected.unsigned", 0))
    other_kinds = (after.get("pilot_command.rejected", 0)
                   - before.get("pilot_command.rejected", 0) - unsigned)
    sys.stderr.write(
        f"\n[stranger] no certificate refused at open: TLS {no_cert}, plain TCP {plain}; "
        f"{FORGED} takeovers with the telemetry certificate + {FORGED} with the ground "
        f"certificate and no key -> takeovers obeyed "
        f"{after.get('pilot_takeovers', 0) - before.get('pilot_takeovers', 0)}, refused "
        f"`unsigned` {unsigned}, counted as other kinds {other_kinds}; "
        f"load {os.getloadavg()[0]:.1f}\n")
    assert no_cert and plain
    assert after.get("pilot_takeovers", 0) == before.get("pilot_takeovers", 0) == 0
    assert after.get("pilot_foreign", 0) == before.get("pilot_foreign", 0)  # none got that far
    # Only the ground-certificate stranger's reached the controller (each one refused as
    # unsigned or, in a burst, dropped by the mailbox): the telemetry one's were never routed.
    assert FORGED - 5 <= unsigned <= FORGED, (before, after)

    records = [json.loads(line) for line in probe_out.read_text().splitlines() if line]
    # What crossed the radio link before the cut: the ground's view, through the ACL.
    assert seen_before_cut.get("controller/status", 0) > 100, seen_before_cut
    assert seen_before_cut.get("sim/truth", 0) > 100, seen_before_cut
    assert any(k.startswith("health/") for k in seen_before_cut), seen_before_cut
    assert "imu" not in seen_before_cut and "motors/command" not in seen_before_cut, (
        f"the onboard loop leaked onto the radio link: {seen_before_cut}")

    motors = [r["t"] for r in records if r["kind"] == "motor"]
    imu = [r["t"] for r in records if r["kind"] == "imu"]
    before = sum(cut_s - WINDOW_S <= t < cut_s for t in motors) / WINDOW_S
    after = sum(cut_s + 0.5 <= t < cut_s + 0.5 + WINDOW_S for t in motors) / WINDOW_S
    imu_after = sum(cut_s + 0.5 <= t < cut_s + 0.5 + WINDOW_S for t in imu) / WINDOW_S
    statuses = [r for r in records if r["kind"] == "status"]
    armed_before = [r for r in statuses if r["t"] < cut_s and r["armed"]]
    assert armed_before and armed_before[-1]["failsafe"] == "ok", statuses[-5:]
    failsafe = next((r for r in statuses if r["t"] >= cut_s and r["failsafe"] != "ok"), None)
    assert failsafe is not None, "no failsafe after the ground link was cut"
    failsafe_after_s = failsafe["t"] - cut_s
    sys.stderr.write(
        f"\n[link cut] onboard motor commands {before:.1f}/s in the {WINDOW_S:.0f} s before the "
        f"cut, {after:.1f}/s after (IMU {imu_after:.1f}/s); failsafe "
        f"{failsafe['failsafe']} {failsafe_after_s:.3f} s after the cut (pilot timeout "
        f"{PILOT_TIMEOUT_S} s, the last command was <= 20 ms older); "
        f"load {os.getloadavg()[0]:.1f}\n")
    # The loop is the driver's 100 Hz IMU answered by the controller: the cut must not slow it
    # (a ratio, measured side by side, so a loaded machine does not fail it).
    assert after >= 0.9 * before, (before, after)
    assert after > 50, after
    # On time: the pilot timeout after the last pilot command (which is at most one 50 Hz
    # period before the cut), plus one control step; generous upper bound for a loaded host.
    assert PILOT_TIMEOUT_S - 0.05 <= failsafe_after_s <= PILOT_TIMEOUT_S + 0.5, failsafe_after_s
