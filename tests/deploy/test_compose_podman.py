"""docker-compose.yml really run, in containers, with Debian's podman and podman-compose.

What it does, as a user would on a fresh clone: copies the repository's files (what `git clone`
gives: tracked and not ignored, as they are in the work tree) to a new folder and runs
`podman-compose up -d` there, which builds the image from that build context (the project from
its sources, the dependencies from the package index) and starts the session; then watches from
the host over the published router port that the vehicle arms and flies, asks the web viewer's
port for its page, runs every container's health check (the heartbeats), stops the session and
checks that the last motor command on the wire is the controller's disarmed neutral and that
every service exited through its own exit path (code 0, not killed), then brings it down.

Substitutions, only where this machine forces them (each printed when the test runs): podman for
the Docker engine, podman-compose for `docker compose`, deploy/container/containers.conf (raised
nofile/nproc limits, runc); where no image registry answers, a Python base built from Debian's
own packages by deploy/container/base-image.sh (cached in podman's store) for python:3.11-slim;
and where the host trusts a CA bundle of its own (a TLS-intercepting proxy in front of the
package index), that bundle added to the base image for pip. Without systemd as init, podman
does not run health checks on a timer (it logs one `level=error` line per container saying so
and health stays "starting"); the test runs them itself (`podman healthcheck run`), which
turns them "healthy".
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
from pathlib import Path

import pytest

from schemas.controller import ControllerStatus
from schemas.motors import MotorCommand
from schemas.topics import CONTROLLER_STATUS, MOTOR_COMMAND, SIM_TRUTH
from schemas.truth import VehicleTruth
from tests.helpers.procs import REPO, free_port, tracked_copy

pytestmark = [pytest.mark.slow, pytest.mark.zenoh]

OFFICIAL_BASE = "docker.io/library/python:3.11-slim"
LOCAL_BASE = "localhost/blimp-base:bookworm"
BASE_WITH_HOST_CA = "localhost/blimp-base:host-ca"
IMAGE = "localhost/blimp-assist:test"
CONTAINERS_CONF = REPO / "deploy" / "container" / "containers.conf"
SERVICES = ("router", "driver", "controller", "pilot", "telemetry")


def _say(capsys: pytest.CaptureFixture[str], text: str) -> None:
    with capsys.disabled():
        sys.stderr.write(f"\n[compose test] {text}")


def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "CONTAINERS_CONF": str(CONTAINERS_CONF), **extra}


def _run(argv: list[str], timeout_s: float, cwd: Path = REPO,
         **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=cwd, env=_env(**env), capture_output=True, text=True,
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


def _host_ca_bundle() -> Path | None:
    """The CA bundle pip on this host is told to trust (PIP_CERT, pip's `cert`), if any."""
    named = os.environ.get("PIP_CERT")
    if not named:
        config = subprocess.run([sys.executable, "-m", "pip", "config", "get", "global.cert"],
                                capture_output=True, text=True, timeout=60)
        named = config.stdout.strip() if config.returncode == 0 else ""
    return Path(named) if named and Path(named).is_file() else None


def _with_host_ca(base: str, work: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """`base` plus the host's CA bundle for pip, where the host has one; else `base`."""
    bundle = _host_ca_bundle()
    if bundle is None:
        return base
    context = work / "host-ca"
    context.mkdir()
    shutil.copy(bundle, context / "host-ca.crt")
    (context / "Containerfile").write_text(
        f"FROM {base}\nCOPY host-ca.crt /etc/ssl/certs/host-ca.crt\n"
        "ENV PIP_CERT=/etc/ssl/certs/host-ca.crt\n")
    built = _run(["podman", "build", "-q", "-t", BASE_WITH_HOST_CA, str(context)], 300)
    assert built.returncode == 0, built.stderr[-2000:]
    _say(capsys, f"base image: SUBSTITUTED {BASE_WITH_HOST_CA} = {base} + this host's CA bundle "
                 f"({bundle}) as PIP_CERT: pip on this host is told to trust that bundle (the "
                 "package index is reached through it), so pip in the build is too")
    return BASE_WITH_HOST_CA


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


def _wait_router(port: int, up: subprocess.Popen[str], timeout_s: float) -> None:
    """Until the router's published port accepts connections; fails at once if `up` failed."""
    import socket

    deadline = time.monotonic() + timeout_s
    up_done_s: float | None = None
    while True:
        code = up.poll()
        if code not in (None, 0):
            out, err = up.communicate(timeout=30)
            raise AssertionError(f"`up` failed ({code}):\n{out[-2000:]}{err[-2000:]}")
        with suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=1.0):
            return
        if code == 0:
            up_done_s = up_done_s or time.monotonic()
            # `up` is done (podman-compose exits 0 even when a container failed to start)
            assert time.monotonic() - up_done_s < 60, f"`up` ended; nothing listens on {port}"
        assert time.monotonic() < deadline, f"no router on {port} within {timeout_s:.0f} s"
        time.sleep(0.2)


def _wait(what: str, condition, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout_s:.0f} s")
        time.sleep(0.2)


@pytest.mark.timeout(1200)
def test_compose_session_flies_in_podman(capsys, tmp_path):
    reason = _podman_can_run()
    if reason is not None:
        pytest.skip(f"podman cannot run here: {reason}")
    _say(capsys, "substituted: podman for the Docker engine, podman-compose for `docker "
                 "compose`, CONTAINERS_CONF=deploy/container/containers.conf (nofile/nproc "
                 "limits, runc); health checks run by the test (no systemd timers here)")
    base = _with_host_ca(_base_image(capsys), tmp_path, capsys)
    clone = tracked_copy(tmp_path / "clone")

    project = f"blimptest{os.getpid()}"
    ports = {"BLIMP_ROUTER_PORT": free_port(), "BLIMP_WEB_PORT": free_port(),
             "BLIMP_GRPC_PORT": free_port()}
    compose_env = {k: str(v) for k, v in ports.items()}
    compose_env.update(BLIMP_IMAGE=IMAGE, BLIMP_BASE_IMAGE=base)
    compose = ["podman-compose", "-p", project]
    # `up` builds only an image it does not find: untag an earlier run's (its layers stay, so
    # the dependency layer is reused while pyproject.toml does not change) so this run builds
    # from this clone, as a user's first `docker compose up` does.
    earlier = _run(["podman", "image", "inspect", "--format", "{{.Id}}", IMAGE], 60).stdout.strip()
    _run(["podman", "untag", IMAGE], 60)

    def names() -> dict[str, str]:
        out = _run(["podman", "ps", "-a", "--filter", f"label=io.podman.compose.project={project}",
                    "--format", "{{.Names}}"], 30).stdout.split()
        return {s: n for n in out for s in SERVICES if n == f"{project}_{s}_1"}

    def logs() -> str:
        return "\n".join(f"--- {s}:\n" + _run(["podman", "logs", "--tail", "15", n], 30).stderr
                         for s, n in names().items())

    def health(name: str) -> str:
        return _run(["podman", "inspect", "--format", "{{.State.Health.Status}}", name],
                    30).stdout.strip()

    try:
        started = time.monotonic()
        # `up` runs in the background and the host's watcher joins as soon as the router
        # listens: the flight (~19 s armed) starts only once the four other containers are up,
        # after the router, so the watcher sees it from its start however slow `up` is.
        up_proc = subprocess.Popen([*compose, "up", "-d"], cwd=clone, env=_env(**compose_env),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   stdin=subprocess.DEVNULL)
        _wait_router(ports["BLIMP_ROUTER_PORT"], up_proc, 900)
        with _watch(ports["BLIMP_ROUTER_PORT"]) as watcher:
            up_out, up_err = up_proc.communicate(timeout=600)
            built = _run(["podman", "image", "exists", IMAGE], 30).returncode == 0
            assert built, f"`up` built no image {IMAGE}:\n{up_out[-3000:]}{up_err[-3000:]}"
            now = _run(["podman", "image", "inspect", "--format", "{{.Id}}", IMAGE], 60).stdout
            if earlier and earlier != now.strip():  # the previous run's image, untagged above:
                _run(["podman", "rmi", earlier], 120)  # only its unshared layers go
            # podman-compose 1.0.3 exits 0 even when a container fails: check the containers.
            running = names()
            assert set(running) == set(SERVICES), f"{up_err[-2000:]}\n{logs()}"
            _say(capsys, f"`podman-compose up -d` in a fresh clone: image built from the clone "
                         f"and five containers started in {time.monotonic() - started:.0f} s")
            try:
                _wait("the vehicle arms (ControllerStatus.armed seen from the host)",
                      lambda: watcher.armed_seen, 120)
            except AssertionError as exc:
                raise AssertionError(f"{exc}\n{logs()}") from None  # what each service said
            for service, name in names().items():
                check = _run(["podman", "healthcheck", "run", name], 60)
                assert check.returncode == 0, f"{service} unhealthy: {check.stdout}{logs()}"
                assert health(name) == "healthy", f"{service}: health {health(name)!r}"
            _wait("the vehicle flies 1 m north (sim truth from the host)",
                  lambda: watcher.flown_m() > 1.0, 60)
            _say(capsys, f"armed and flew {watcher.flown_m():.1f} m, "
                         f"{time.monotonic() - started:.0f} s after `up`")
            with urllib.request.urlopen(
                    f"http://127.0.0.1:{ports['BLIMP_WEB_PORT']}/", timeout=10) as page:
                assert page.status == 200
                assert b"<html" in page.read(4096).lower()
            stop = _run([*compose, "stop"], 180, cwd=clone, **compose_env)
            assert stop.returncode == 0, stop.stderr[-2000:]
            # The controller's disarmed neutral is its last word: once its container has
            # exited, wait until that command (or nothing newer) has reached the watcher.
            _wait("the controller's last motor command reaches the host",
                  lambda: watcher.last_motor is not None and not watcher.last_motor.armed, 10)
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
        if "up_proc" in locals() and up_proc.poll() is None:
            up_proc.kill()
            up_proc.communicate(timeout=30)
        _run([*compose, "down"], 300, cwd=clone, **compose_env)
        # podman-compose 1.0.3's `down` leaves the network it made: remove it too.
        _run(["podman", "network", "rm", "-f", f"{project}_default"], 60)
    assert names() == {}, "containers left after `down`"
