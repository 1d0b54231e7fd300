"""`blimp sim`: the four services as child processes on loopback Zenoh peers, no router needed.

Each child listens on its own loopback port and connects to every other child's port, so the
session works where multicast scouting does not (containers, CI). Children are stopped in a
safety order on Ctrl-C, at the end of the duration, or when any child fails: pilot first (it
sends a neutral command), then the controller (it sends neutral motors), then the driver, and
telemetry last so the recording holds the shutdown. Children get SIGTERM if this process dies.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

SERVICES = ("driver", "controller", "pilot", "telemetry")
STOP_ORDER = ("pilot", "controller", "driver", "telemetry")
_PR_SET_PDEATHSIG = 1


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _die_with_parent(parent_pid: int) -> None:  # pragma: no cover - runs between fork and exec
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:  # the parent died before the prctl took effect
        os._exit(1)


@dataclass
class SimConfig:
    vehicle_id: str = "blimp1"
    duration_s: float | None = None
    pilot: str = "script:default"
    mode: str = "assist_turn"
    lockstep: bool = False
    seed: int = 0
    extra_connect: tuple[str, ...] = ()
    telemetry: bool = True
    telemetry_args: tuple[str, ...] = ()
    driver_args: tuple[str, ...] = ()
    controller_args: tuple[str, ...] = ()
    pilot_args: tuple[str, ...] = ()
    stop_timeout_s: float = 5.0
    ports: dict[str, int] = field(default_factory=dict)


class Child:
    def __init__(self, name: str, argv: list[str], out: object, *, terminal: bool = False) -> None:
        self.name = name
        self.argv = argv
        self.proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            # The keyboard pilot reads the terminal; every other child gets no input.
            stdin=None if terminal else subprocess.DEVNULL,
            start_new_session=True, text=True, bufsize=1,
            preexec_fn=functools.partial(_die_with_parent, os.getpid()),
            env={**os.environ, "PYTHONUNBUFFERED": "1", "RERUN_ANALYTICS": "0"},
        )
        self.stopping = False
        self._reader = threading.Thread(target=self._pump, args=(out,), daemon=True)
        self._reader.start()

    def _pump(self, out: object) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            print(f"[{self.name:<10}] {line.rstrip()}", file=out, flush=True)  # type: ignore[call-overload]

    def stop(self, timeout_s: float) -> int:
        self.stopping = True
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(2.0)
        self._reader.join(timeout=2.0)
        return self.proc.returncode


def child_argv(name: str, config: SimConfig) -> list[str]:
    cli = [sys.executable, "-m", "services.cli", name, "--vehicle-id", config.vehicle_id,
           "--listen", f"tcp/127.0.0.1:{config.ports[name]}"]
    for other, port in config.ports.items():
        if other != name:
            cli += ["--connect", f"tcp/127.0.0.1:{port}"]
    for endpoint in config.extra_connect:
        cli += ["--connect", endpoint]
    clock = ["--lockstep"] if config.lockstep else []
    if name == "driver":
        cli += ["--backend", "sim", "--seed", str(config.seed), *clock, *config.driver_args]
        # Start the flight only when everyone listens, so the recording and the script begin
        # at the first sample (a lockstep flight may otherwise end before telemetry is up).
        for other in config.ports:
            if other != "driver":
                cli += ["--wait-for", other]
        if config.lockstep and config.duration_s is not None:
            cli += ["--duration", str(config.duration_s)]
    elif name == "controller":
        cli += ["--flight-mode", config.mode, *clock, *config.controller_args]
    elif name == "pilot":
        cli += ["--input", config.pilot, *clock, "--set", "wait_for_vehicle=true",
                *config.pilot_args]
    elif name == "telemetry":
        cli += list(config.telemetry_args)
        if config.pilot.startswith("synthetic"):
            cli += ["--set", f"rings={json.dumps([_synthetic_ring()])}"]
    return cli


def _synthetic_ring() -> dict[str, object]:
    """The synthetic pilot's target ring, drawn by telemetry in the 3D scene."""
    from services.pilot.service import PilotConfig

    ring = PilotConfig().ring
    return {"center_ned_m": list(ring.centre_ned_m), "radius_m": ring.radius_m,
            "normal_ned": list(ring.normal_ned)}


def run_sim(config: SimConfig, out: object = sys.stdout) -> int:
    """Run the session; returns 0 on a clean end, 1 if any child failed."""
    names = [n for n in SERVICES if n != "telemetry" or config.telemetry]
    config.ports = {n: free_tcp_port() for n in names}
    stop = threading.Event()
    reason = {"why": "duration"}

    def on_signal(signum: int, _frame: object) -> None:
        reason["why"] = signal.Signals(signum).name
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    children: dict[str, Child] = {}
    failed: list[str] = []
    try:
        for name in names:
            keyboard = name == "pilot" and config.pilot.startswith("keyboard")
            children[name] = Child(name, child_argv(name, config), out, terminal=keyboard)
        started = time.monotonic()
        while not stop.is_set():
            for name, child in children.items():
                code = child.proc.poll()
                if code is None:
                    continue
                if name == "driver" and config.lockstep and code == 0:
                    reason["why"] = "lockstep duration reached"
                else:
                    failed.append(f"{name} exited with code {code}")
                    reason["why"] = failed[-1]
                stop.set()
                break
            if (not config.lockstep and config.duration_s is not None
                    and time.monotonic() - started >= config.duration_s):
                break
            stop.wait(0.05)
    finally:
        print(f"[sim       ] stopping ({reason['why']})", file=out, flush=True)  # type: ignore[call-overload]
        for name in STOP_ORDER:
            child = children.get(name)
            if child is None:
                continue
            was_running = child.proc.poll() is None
            code = child.stop(config.stop_timeout_s)
            # A child that we stopped may exit 0 or by SIGTERM; anything else is a failure.
            if was_running and code not in (0, -signal.SIGTERM):
                failed.append(f"{name} exited with code {code} on stop")
        for s, handler in previous.items():
            signal.signal(s, handler)
    for line in failed:
        print(f"[sim       ] FAILED: {line}", file=out, flush=True)  # type: ignore[call-overload]
    return 1 if failed else 0


def resolve_pilot(spec: str, maneuvers_dir: Path) -> str:
    """`script:default` names a file shipped in deploy/maneuvers."""
    if spec.startswith("script:"):
        target = spec.split(":", 1)[1]
        path = Path(target)
        if not path.suffix and not path.exists():
            path = maneuvers_dir / f"{target}.txt"
        return f"script:{path}"
    return spec
