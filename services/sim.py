"""`blimp sim`: the four services as child processes on loopback Zenoh peers, no router needed.

Each child listens on its own loopback port and connects to every other child's port, so the
session works where multicast scouting does not (containers, CI). The endpoints are printed and
written to the vehicle's session file (`services.session`), so `blimp param get`, `blimp
telemetry`, a second pilot or a MAVLink bridge attach with no flags.

A session ends at `--duration`, on Ctrl-C, when any child fails, or when a scripted or synthetic
pilot's task is done (script ended, ring passed or given up): the pilot then exits 0 after a
line `task done: <what>`, and the sim prints a one-line summary with the recording's path.
Children are stopped in a safety order: pilot first (it sends a neutral command), then the
controller (it sends neutral motors), then the driver, and telemetry last so the recording holds
the shutdown. Children get SIGTERM if this process dies.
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
TASK_DONE = "task done: "
"""A pilot's log line that says its task ended (the sim reads it from the pilot's output)."""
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
    flight_mode: str | None = None
    """Initial flight mode; None: the controller's default."""
    lockstep: bool = False
    seed: int = 0
    extra_connect: tuple[str, ...] = ()
    telemetry: bool = True
    telemetry_args: tuple[str, ...] = ()
    driver_args: tuple[str, ...] = ()
    controller_args: tuple[str, ...] = ()
    pilot_args: tuple[str, ...] = ()
    vehicle_file: Path | None = None
    """Vehicle TOML for the driver, the controller and telemetry's 3D view."""
    recording: Path | None = None
    """The .rrd telemetry writes (for the summary and the session file)."""
    stop_timeout_s: float = 5.0
    ports: dict[str, int] = field(default_factory=dict)
    # A secured session (services/secure.py): each child's Zenoh arguments instead of the
    # loopback peer mesh, a router started first and stopped last, and the services whose
    # heartbeats the driver waits for (telemetry may publish nothing there).
    zenoh_args: dict[str, tuple[str, ...]] = field(default_factory=dict)
    router_argv: tuple[str, ...] = ()
    wait_for: tuple[str, ...] | None = None


class Child:
    def __init__(self, name: str, argv: list[str], out: object, *, terminal: bool = False,
                 vehicle_id: str = "") -> None:
        self.name = name
        self.vehicle_id = vehicle_id
        self.argv = argv
        # The keyboard pilot owns the terminal (its UI on stdout, keys on stdin; its log goes
        # to `out`, a file then); every other child gets no input and a pipe we prefix.
        self.proc = subprocess.Popen(
            argv, stdout=None if terminal else subprocess.PIPE,
            stderr=out if terminal else subprocess.STDOUT,  # type: ignore[arg-type]
            stdin=None if terminal else subprocess.DEVNULL,
            start_new_session=True, text=True, bufsize=1,
            preexec_fn=functools.partial(_die_with_parent, os.getpid()),
            env={**os.environ, "PYTHONUNBUFFERED": "1", "RERUN_ANALYTICS": "0"},
        )
        self.stopping = False
        self.task_done: str | None = None
        self.reader = threading.Thread(target=self._pump, args=(out,), daemon=True)
        self.reader.start()

    def _pump(self, out: object) -> None:
        if self.proc.stdout is None:
            return  # the terminal's: nothing to read
        for line in self.proc.stdout:
            if TASK_DONE in line:
                self.task_done = line.split(TASK_DONE, 1)[1].strip()
            if line.startswith("web viewer: ") and self.vehicle_id:
                from services.session import update_session

                with contextlib.suppress(OSError, ValueError):
                    update_session(self.vehicle_id, web_url=line.split()[2])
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
        self.reader.join(timeout=2.0)
        return self.proc.returncode


def child_argv(name: str, config: SimConfig) -> list[str]:
    cli = [sys.executable, "-m", "services.cli", name, "--vehicle-id", config.vehicle_id]
    if name in config.zenoh_args:
        cli += list(config.zenoh_args[name])
    else:
        cli += ["--listen", f"tcp/127.0.0.1:{config.ports[name]}"]
        for other, port in config.ports.items():
            if other != name:
                cli += ["--connect", f"tcp/127.0.0.1:{port}"]
    for endpoint in config.extra_connect:
        cli += ["--connect", endpoint]
    clock = ["--lockstep"] if config.lockstep else []
    vehicle_file = ["--vehicle-file", str(config.vehicle_file)] if config.vehicle_file else []
    if name == "driver":
        cli += ["--backend", "sim", "--seed", str(config.seed), *clock, *vehicle_file,
                *config.driver_args]
        # Start the flight only when everyone listens, so the recording and the script begin
        # at the first sample (a lockstep flight may otherwise end before telemetry is up).
        for other in config.ports:
            if other != "driver" and (config.wait_for is None or other in config.wait_for):
                cli += ["--wait-for", other]
        if config.lockstep and config.duration_s is not None:
            cli += ["--duration", str(config.duration_s)]
    elif name == "controller":
        mode = ["--flight-mode", config.flight_mode] if config.flight_mode else []
        cli += [*mode, *clock, *vehicle_file, *config.controller_args]
    elif name == "pilot":
        cli += ["--input", config.pilot, *clock, "--set", "wait_for_vehicle=true",
                "--set", "exit_when_done=true", *config.pilot_args]
    elif name == "telemetry":
        cli += ["--vehicle", config.vehicle_id, *vehicle_file, *config.telemetry_args]
        if _flies_to_ring(config.pilot):
            cli += ["--set", f"rings={json.dumps([_pilot_ring()])}"]
    return cli


def _flies_to_ring(pilot: str) -> bool:
    """The pilot's input kind (a plugin's) flies to the target ring."""
    from services.plugins import pilot_inputs

    kind = pilot_inputs().get(pilot.partition(":")[0])
    return kind is not None and kind.flies_to_ring


def _pilot_ring() -> dict[str, object]:
    """The pilot's target ring, drawn by telemetry in the 3D scene."""
    from services.pilot.service import PilotConfig

    ring = PilotConfig().ring
    return {"center_ned_m": list(ring.centre_ned_m), "radius_m": ring.radius_m,
            "normal_ned": list(ring.normal_ned)}


def _say(out: object, text: str) -> None:
    print(f"[sim       ] {text}", file=out, flush=True)  # type: ignore[call-overload]


def unique_recording_path(folder: Path, vehicle_id: str, now_s: float | None = None) -> Path:
    """`<folder>/<vehicle>-<YYYYmmdd-HHMMSS>.rrd`, with `-2`, `-3`... if that name is taken."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(time.time() if now_s is None else now_s))
    path = folder / f"{vehicle_id}-{stamp}.rrd"
    n = 2
    while path.exists():
        path = folder / f"{vehicle_id}-{stamp}-{n}.rrd"
        n += 1
    return path


def endpoints_of(config: SimConfig) -> tuple[str, ...]:
    return tuple(f"tcp/127.0.0.1:{port}" for port in config.ports.values())


def run_sim(config: SimConfig, out: object = sys.stdout) -> int:
    """Run the session; returns 0 on a clean end, 1 if any child failed."""
    from services.session import new_session, remove_session, write_session

    names = [n for n in SERVICES if n != "telemetry" or config.telemetry]
    config.ports = {n: free_tcp_port() for n in names}
    session_file = write_session(new_session(
        config.vehicle_id, endpoints_of(config), lockstep=config.lockstep,
        recording=str(config.recording) if config.recording else None))
    _say(out, f"session {config.vehicle_id}: {' '.join(endpoints_of(config))} "
              f"(in {session_file}; `blimp param get` and `blimp telemetry` find it)")
    stop = threading.Event()
    reason = {"why": "duration reached"}

    def on_signal(signum: int, _frame: object) -> None:
        reason["why"] = signal.Signals(signum).name
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    children: dict[str, Child] = {}
    failed: list[str] = []
    started = time.monotonic()
    terminal_out = out
    if config.pilot.startswith("keyboard"):
        # The pilot's UI takes the terminal: the services' output goes to a log file instead.
        log_path = (config.recording or unique_recording_path(Path("runs"), config.vehicle_id)
                    ).with_suffix(".log")
        log_path.parent.mkdir(parents=True, exist_ok=True)
        out = log_path.open("a")  # noqa: SIM115 - closed when the session ends
        _say(terminal_out, f"keyboard pilot: the services' output goes to {log_path}")
    try:
        if config.router_argv:
            children["router"] = Child("router", list(config.router_argv), out)
        for name in names:
            keyboard = name == "pilot" and config.pilot.startswith("keyboard")
            children[name] = Child(name, child_argv(name, config), out, terminal=keyboard,
                                   vehicle_id=config.vehicle_id)
        while not stop.is_set():
            for name, child in children.items():
                code = child.proc.poll()
                if code is None:
                    continue
                if name == "driver" and config.lockstep and code == 0:
                    reason["why"] = "lockstep duration reached"
                elif name == "pilot" and code == 0:
                    child.reader.join(timeout=1.0)  # its last lines, the task line among them
                    reason["why"] = f"pilot's task done: {child.task_done or 'input ended'}"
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
        _say(out, f"stopping ({reason['why']})")
        for name in (*STOP_ORDER, "router"):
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
        remove_session(config.vehicle_id)
        if out is not terminal_out:
            out.close()  # type: ignore[attr-defined]
            out = terminal_out
    for line in failed:
        _say(out, f"FAILED: {line}")
    where = (f"; recording {config.recording} (view: blimp replay {config.recording})"
             if config.recording else "")
    verdict = "FAILED" if failed else "ok"
    _say(out, f"session {config.vehicle_id} ended {verdict}: {reason['why']}; "
              f"{time.monotonic() - started:.0f} s wall{where}")
    return 1 if failed else 0


def prepare_pilot(spec: str, maneuvers_dir: Path) -> tuple[str, list[str]]:
    """The pilot child's `--input` and the `--set` pairs its kind needs; a bad script file or
    an unknown kind fails here, in one line, before any child starts."""
    from services.common.config import ConfigError

    resolved = resolve_pilot(spec, maneuvers_dir)
    kind = resolved.split(":", 1)[0]
    if kind == "script":
        from services.pilot.script import load_maneuver

        load_maneuver(Path(resolved.split(":", 1)[1]))
    elif kind not in ("keyboard", "joystick"):
        from services.plugins import input_usage, pilot_inputs

        plugin = pilot_inputs().get(kind)
        if plugin is None:
            raise ConfigError(f"--pilot {spec!r}: use {input_usage()}")
        plugin.check(resolved.partition(":")[2])
    return resolved, []


def recording_target(vehicle_id: str, save: Path | None, *, web: bool, viewer: str | None,
                     env: dict[str, str] | None = None) -> tuple[Path | None, tuple[str, ...]]:
    """Where the session goes: (the .rrd path or None, telemetry's sink arguments).

    With no display and no viewer asked for, it records to `runs/<vehicle>-<date-time>.rrd`.
    """
    environ = os.environ if env is None else env
    has_display = bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))
    path = save
    if path is None and not web and viewer is None and not has_display:
        path = unique_recording_path(Path("runs"), vehicle_id)
    args: list[str] = []
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        args += ["--save", str(path)]
    if web:
        args.append("--web")
    if viewer:
        args += ["--rerun-connect", viewer]
    if has_display and not web and viewer is None:
        args.append("--spawn")
    return path, tuple(args)


def resolve_pilot(spec: str, maneuvers_dir: Path) -> str:
    """`script:default` names a file shipped in deploy/maneuvers."""
    if spec.startswith("script:"):
        target = spec.split(":", 1)[1]
        path = Path(target)
        if not path.suffix and not path.exists():
            path = maneuvers_dir / f"{target}.txt"
        return f"script:{path}"
    return spec
