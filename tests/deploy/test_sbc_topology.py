"""The SBC topology over a real (virtual) radio link, and the ground link cut mid-flight.

The "SBC" is a network namespace joined to the host (the "ground station") by a veth pair, the
stand-in for the radio link. On the SBC: the onboard router (deploy/zenoh/vehicle-router.json5,
with the veth's name for the radio interface and the ground's address filled in), the sim driver
and the controller as its clients on loopback (deploy/zenoh/vehicle-onboard.json5), and a probe
that records, onboard, when each IMU sample, motor command and status arrives. On the ground:
the ground router (router.json5's settings), the scripted pilot, and a watcher of `blimp/**`.

Shown: the controller arms from the ground pilot's commands; the ground sees status, truth and
heartbeats but never an IMU sample or a motor command (they stay onboard); then the radio link
is cut (`ip link set ... down` on the SBC side) and, measured onboard, the IMU -> motor loop
keeps its rate and the controller enters the pilot-loss failsafe 0.5 s after the last pilot
command. Needs root (network namespaces); skips with the reason otherwise.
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


def _onboard_router_config(tmp: Path, sbc_if: str, ground_endpoint: str, port: int) -> Path:
    text = (REPO / "deploy" / "zenoh" / "vehicle-router.json5").read_text()
    assert '"wlan0"' in text and "tcp/192.168.4.1:7447" in text and "127.0.0.1:7448" in text
    text = (text.replace('"wlan0"', json.dumps(sbc_if))
            .replace("tcp/192.168.4.1:7447", ground_endpoint)
            .replace("127.0.0.1:7448", f"127.0.0.1:{port}"))
    path = tmp / "vehicle-router.json5"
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

    def on_sample(self, sample) -> None:
        key = str(sample.key_expr)
        suffix = "/".join(key.split("/")[2:])
        with self.lock:
            self.suffixes[suffix] = self.suffixes.get(suffix, 0) + 1
            if suffix == "controller/status" and b'"armed":true' in sample.payload.to_bytes():
                self.armed = True


@pytest.mark.timeout(180)
def test_ground_link_cut_keeps_the_onboard_loop_and_fires_the_failsafe(tmp_path):
    import zenoh

    vehicle = "sbc1"
    with radio_link() as (ns, sbc_if, ground_ip), ExitStack() as stack:
        ground_port = _free_port_on(ground_ip)
        ground_endpoint = f"tcp/{ground_ip}:{ground_port}"
        onboard_port = 17000 + random.randint(0, 2000)  # in the SBC's own namespace: all free
        router_cfg = _onboard_router_config(tmp_path, sbc_if, ground_endpoint, onboard_port)
        client_cfg = _onboard_client_config(tmp_path, onboard_port)
        maneuver = tmp_path / "hold.txt"
        maneuver.write_text("0.0 0 0 0 0 arm\n1.0 0.3 0 0 0\n120.0 end\n")
        py = sys.executable
        netns = ["ip", "netns", "exec", ns]

        ground_router = stack.enter_context(spawn(
            py, "-m", "services.cli", "router", "--zenoh-config",
            str(REPO / "deploy" / "zenoh" / "router.json5"), "--listen", ground_endpoint))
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
            py, "-m", "services.cli", "pilot", "--vehicle-id", vehicle, "--zenoh-mode", "client",
            "--connect", ground_endpoint, "--input", f"script:{maneuver}",
            "--set", "wait_for_vehicle=true"))

        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/endpoints", json.dumps([ground_endpoint]))
        config.insert_json5("connect/timeout_ms", "-1")
        config.insert_json5("scouting/multicast/enabled", "false")
        watcher = GroundWatcher()
        session = stack.enter_context(zenoh.open(config))
        session.declare_subscriber("blimp/**", watcher.on_sample)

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
        time.sleep(WINDOW_S + 1.0)  # a steady armed flight before the cut
        with watcher.lock:
            seen_before_cut = dict(watcher.suffixes)
        cut_s = time.monotonic()
        cut = _ip("link", "set", sbc_if, "down", ns=ns)
        assert cut.returncode == 0, cut.stderr
        time.sleep(WINDOW_S + 1.0)
        assert dead() is None, dead()
        remaining = probe_s - (time.monotonic() - probe_started) + 10
        procs["probe"].wait(timeout=max(remaining, 5))
        with suppress(Exception):
            session.close()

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
