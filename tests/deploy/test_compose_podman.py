"""docker-compose.yml really run, in containers, with Debian's podman and podman-compose.

What it does, as a user would: makes the base image (the official python:3.11-slim if it can be
pulled; otherwise, and said so, a Python base built from Debian's own packages by debootstrap,
cached in podman's image store so later runs reuse it), builds the project's image from a
wheelhouse made on the host, brings the compose file up, watches from the host over the
published router port that the vehicle arms and flies, asks the web viewer's port for its page,
runs every container's health check (the heartbeats), stops the session and checks that the
last motor command on the wire is the controller's disarmed neutral and that every service
exited through its own exit path (code 0, not killed), then brings it down.

Substitutions (printed when the test runs): podman for the Docker engine, podman-compose for
`docker compose`, deploy/container/containers.conf (raised nofile/nproc limits, runc), and the
local base image where no registry is reachable. Without systemd as init, podman does not run
health checks on a timer; the test runs them itself (`podman healthcheck run`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager, suppress

import pytest

from schemas.controller import ControllerStatus
from schemas.motors import MotorCommand
from schemas.topics import CONTROLLER_STATUS, MOTOR_COMMAND, SIM_TRUTH
from schemas.truth import VehicleTruth
from tests.helpers.procs import REPO, free_port

pytestmark = [pytest.mark.slow, pytest.mark.zenoh]

OFFICIAL_BASE = "docker.io/library/python:3.11-slim"
LOCAL_BASE = "localhost/blimp-base:bookworm"
IMAGE = "localhost/blimp-assist:test"
CONTAINERS_CONF = REPO / "deploy" / "container" / "containers.conf"
SERVICES = ("router", "driver", "controller", "pilot", "telemetry")


def _say(capsys: pytest.CaptureFixture[str], text: str) -> None:
    with capsys.disabled():
        sys.stderr.write(f"\n[compose test] {text}")


def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "CONTAINERS_CONF": str(CONTAINERS_CONF), **extra}


def _run(argv: list[str], timeout_s: float, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=REPO, env=_env(**env), capture_output=True, text=True,
                          timeout=timeout_s, stdin=subprocess.DEVNULL)


def _podman_can_run() -> str | None:
    """None if podman can run a container here, else the reason it cannot."""
    if shutil.which("podman") is None or shutil.which("podman-compose") is None:
        return ("podman/podman-compose not installed (deploy/setup/system-deps.sh installs "
                "them with apt-get; no apt-get or no root here)")
    info = _run(["podman", "info", "--format", "{{.Host.OCIRuntime.Name}}"], 60)
    if info.returncode != 0:
        return f"`podman info` fails: {(info.stderr.strip().splitlines() or ['?'])[-1]}"
    return None


def _base_image(capsys: pytest.CaptureFixture[str]) -> str:
    if _run(["podman", "image", "exists", OFFICIAL_BASE], 30).returncode == 0:
        _say(capsys, f"base image: {OFFICIAL_BASE} (already pulled)")
        return OFFICIAL_BASE
    if _run(["podman", "image", "exists", LOCAL_BASE], 30).returncode == 0:
        _say(capsys, f"base image: SUBSTITUTED {LOCAL_BASE} (Debian bookworm's python3, built "
                     "earlier by deploy/container/base-image.sh; cached, not rebuilt, no pull "
                     "tried)")
        return LOCAL_BASE
    try:
        pull = _run(["podman", "pull", "-q", OFFICIAL_BASE], 120)
        pulled, why = pull.returncode == 0, (pull.stderr.strip().splitlines() or ["?"])[-1]
    except subprocess.TimeoutExpired:
        pulled, why = False, "pull timed out after 120 s"
    if pulled:
        _say(capsys, f"base image: {OFFICIAL_BASE} (pulled)")
        return OFFICIAL_BASE
    _say(capsys, f"no image registry reachable ({why[:160]}); building a Python base from "
                 "Debian's packages with debootstrap (deploy/container/base-image.sh) ...")
    started = time.monotonic()
    built = _run(["bash", "deploy/container/base-image.sh", LOCAL_BASE], 900)
    assert built.returncode == 0, built.stderr[-2000:]
    _say(capsys, f"base image: SUBSTITUTED {LOCAL_BASE}, built in "
                 f"{time.monotonic() - started:.0f} s (cached for later runs)")
    return LOCAL_BASE


def _build_image(base: str, capsys: pytest.CaptureFixture[str]) -> None:
    started = time.monotonic()
    wheels = _run(["bash", "deploy/container/wheelhouse.sh", "vehicle,ground"], 600,
                  PYTHON=sys.executable)
    assert wheels.returncode == 0, wheels.stderr[-2000:]
    build = _run(["podman", "build", "-q", "-f", "deploy/Dockerfile", "--build-arg",
                  f"BASE_IMAGE={base}", "-t", IMAGE, "."], 900)
    assert build.returncode == 0, build.stderr[-3000:]
    _say(capsys, f"image {IMAGE} built on {base} in {time.monotonic() - started:.0f} s "
                 "(wheelhouse on the host, no network in the build)")


class Watcher:
    """A Zenoh client on the host, on the router's published port: what the session shows."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.armed_seen = False
        self.first_north_m: float | None = None
        self.north_m: float | None = None
        self.last_motor: MotorCommand | None = None
        self.motor_count = 0

    def on_status(self, sample) -> None:
        status = ControllerStatus.model_validate_json(sample.payload.to_bytes())
        with self.lock:
            self.armed_seen |= status.armed

    def on_truth(self, sample) -> None:
        truth = VehicleTruth.model_validate_json(sample.payload.to_bytes())
        with self.lock:
            if self.first_north_m is None:
                self.first_north_m = truth.position_m[0]
            self.north_m = truth.position_m[0]

    def on_motor(self, sample) -> None:
        command = MotorCommand.model_validate_json(sample.payload.to_bytes())
        with self.lock:
            self.last_motor = command
            self.motor_count += 1

    def flown_m(self) -> float:
        with self.lock:
            if self.first_north_m is None or self.north_m is None:
                return 0.0
            return self.north_m - self.first_north_m


@contextmanager
def _watch(router_port: int) -> Iterator[Watcher]:
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{router_port}"]')
    config.insert_json5("connect/timeout_ms", "-1")  # the router container may not be up yet
    config.insert_json5("scouting/multicast/enabled", "false")
    watcher = Watcher()
    with zenoh.open(config) as session:
        subs = [
            session.declare_subscriber(CONTROLLER_STATUS.key("blimp1"), watcher.on_status),
            session.declare_subscriber(SIM_TRUTH.key("blimp1"), watcher.on_truth),
            session.declare_subscriber(MOTOR_COMMAND.key("blimp1"), watcher.on_motor),
        ]
        try:
            yield watcher
        finally:
            for sub in subs:
                with suppress(Exception):
                    sub.undeclare()


def _wait(what: str, condition, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout_s:.0f} s")
        time.sleep(0.2)


@pytest.mark.timeout(1200)
def test_compose_session_flies_in_podman(capsys):
    reason = _podman_can_run()
    if reason is not None:
        pytest.skip(f"podman cannot run here: {reason}")
    _say(capsys, "substituted: podman for the Docker engine, podman-compose for `docker "
                 "compose`, CONTAINERS_CONF=deploy/container/containers.conf (nofile/nproc "
                 "limits, runc); health checks run by the test (no systemd timers here)")
    base = _base_image(capsys)
    _build_image(base, capsys)

    project = f"blimptest{os.getpid()}"
    ports = {"BLIMP_ROUTER_PORT": free_port(), "BLIMP_WEB_PORT": free_port(),
             "BLIMP_GRPC_PORT": free_port()}
    compose_env = {k: str(v) for k, v in ports.items()}
    compose_env.update(BLIMP_IMAGE=IMAGE, BLIMP_BASE_IMAGE=base)
    compose = ["podman-compose", "-p", project]

    def names() -> dict[str, str]:
        out = _run(["podman", "ps", "-a", "--filter", f"label=io.podman.compose.project={project}",
                    "--format", "{{.Names}}"], 30).stdout.split()
        return {s: n for n in out for s in SERVICES if n == f"{project}_{s}_1"}

    def logs() -> str:
        return "\n".join(f"--- {s}:\n" + _run(["podman", "logs", "--tail", "15", n], 30).stderr
                         for s, n in names().items())

    try:
        started = time.monotonic()
        up = _run([*compose, "up", "-d"], 300, **compose_env)
        # podman-compose 1.0.3 exits 0 even when a container fails: check the containers.
        running = names()
        assert set(running) == set(SERVICES), f"{up.stderr[-2000:]}\n{logs()}"
        # The status is published at 100 Hz while armed (the script flies ~19 s armed), so a
        # watcher that connects a few seconds after `up` misses nothing it checks.
        with _watch(ports["BLIMP_ROUTER_PORT"]) as watcher:
            _wait("the vehicle arms (ControllerStatus.armed seen from the host)",
                  lambda: watcher.armed_seen, 120)
            for service, name in names().items():
                check = _run(["podman", "healthcheck", "run", name], 60)
                assert check.returncode == 0, f"{service} unhealthy: {check.stdout}{logs()}"
            _wait("the vehicle flies 1 m north (sim truth from the host)",
                  lambda: watcher.flown_m() > 1.0, 60)
            _say(capsys, f"armed and flew {watcher.flown_m():.1f} m, "
                         f"{time.monotonic() - started:.0f} s after `up`")
            with urllib.request.urlopen(
                    f"http://127.0.0.1:{ports['BLIMP_WEB_PORT']}/", timeout=10) as page:
                assert page.status == 200
                assert b"<html" in page.read(4096).lower()
            stop = _run([*compose, "stop"], 180, **compose_env)
            assert stop.returncode == 0, stop.stderr[-2000:]
            time.sleep(0.5)
            with watcher.lock:
                last = watcher.last_motor
            assert last is not None and watcher.motor_count > 100
            assert not last.armed and all(t == 0.0 for t in last.throttle_norm), last
        codes = {service: _run(["podman", "inspect", "--format", "{{.State.ExitCode}}", name],
                               30).stdout.strip() for service, name in names().items()}
        _say(capsys, f"exit codes after `stop`: {codes}")
        # The services on the motor path must leave through their own exit path (SIGTERM ->
        # neutral), not be killed at the grace period's end (137).
        for service in ("router", "driver", "controller", "pilot"):
            assert codes[service] == "0", f"{service} exit code {codes[service]}\n{logs()}"
    finally:
        _run([*compose, "down"], 300, **compose_env)
        # podman-compose 1.0.3's `down` leaves the network it made: remove it too.
        _run(["podman", "network", "rm", "-f", f"{project}_default"], 60)
    assert names() == {}, "containers left after `down`"
