"""A flight over real Zenoh processes for the fault tests: `blimp driver` and `blimp controller`
as child processes, and this process's own session as the ground station (a pilot publishing at
50 Hz with sticks the test sets, and a recorder of everything with arrival times).

Every child has a hard timeout through the test's pytest timeout and is killed on exit.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from schemas.common import Header
from schemas.pilot import PilotCommand
from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    SIM_TRUTH,
)
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from tests.helpers.procs import BLIMP, REPO, env, free_port, wait_listening
from tests.helpers.vehicle_state import label


@dataclass
class Recorded:
    arrival_s: float
    message: Any


@dataclass
class Ground:
    """The pilot and the recorder, on one session."""

    bus: ZenohBus
    surge: float = 0.0
    arm: bool = False
    mode_request: Any = None
    publishing: bool = True
    put_s: float = 0.0
    """When the pilot thread last put a command (monotonic s)."""
    lock: threading.Lock = field(default_factory=threading.Lock)
    log: dict[str, list[Recorded]] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)

    def start(self) -> None:
        for topic in (MOTOR_COMMAND, CONTROLLER_STATUS, IMU, SIM_TRUTH, HEARTBEAT):
            self.bus.subscribe(topic, self._recorder(topic.name))
        self._pub = self.bus.publisher(PILOT_COMMAND)
        self._thread = threading.Thread(target=self._pilot, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)

    def _recorder(self, name: str) -> Callable[[Any, str], None]:
        def on(message: Any, _key: str) -> None:
            arrival = time.monotonic()
            with self.lock:
                self.log.setdefault(name, []).append(Recorded(arrival, message))
        return on

    def _pilot(self) -> None:
        seq, t0 = 0, time.monotonic()
        while not self._stop.wait(0.02):
            if not self.publishing:
                continue
            self._pub.put(PilotCommand(
                header=Header(source="pilot", seq=seq, stamp_s=time.monotonic() - t0),
                surge_norm=self.surge, arm=self.arm, mode_request=self.mode_request))
            self.put_s = time.monotonic()
            seq += 1

    def since(self, name: str, t_s: float) -> list[Recorded]:
        with self.lock:
            return [r for r in self.log.get(name, []) if r.arrival_s >= t_s]

    def wait_for(self, name: str, predicate: Callable[[Any], bool], after_s: float,
                 timeout_s: float = 15.0) -> Recorded:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for r in self.since(name, after_s):
                if predicate(r.message):
                    return r
            time.sleep(0.01)
        raise AssertionError(f"no {name} matching within {timeout_s} s; {self.last_state()}")

    def wait_count(self, name: str, count: int, after_s: float,
                   predicate: Callable[[Any], bool] = lambda _m: True,
                   timeout_s: float = 15.0) -> list[Recorded]:
        """Until `count` messages of `name` matching `predicate` arrived after `after_s`: a span
        measured in the vehicle's own messages, not in the test's sleeping."""
        deadline = time.monotonic() + timeout_s
        while True:
            got = [r for r in self.since(name, after_s) if predicate(r.message)]
            if len(got) >= count:
                return got
            if time.monotonic() > deadline:
                raise AssertionError(f"only {len(got)} of {count} {name} within {timeout_s} s; "
                                     f"{self.last_state()}")
            time.sleep(0.01)

    def seen(self, steps: int = 5) -> None:
        """Until the sticks set now were put and the controller stepped `steps` times since
        (its statuses, one per IMU sample): e.g. a release is seen before the next press."""
        set_s = time.monotonic()
        deadline = set_s + 5.0
        while self.put_s <= set_s:
            assert time.monotonic() < deadline, "the pilot thread put nothing for 5 s"
            time.sleep(0.005)
        self.wait_count("controller_status", steps, self.put_s)

    def last_state(self) -> str:
        """What the vehicle last said it was doing: the reason a wait failed."""
        with self.lock:
            status = self.log.get("controller_status", [])[-1:]
            motor = self.log.get("motor_command", [])[-1:]
        said = []
        if status:
            m = status[0].message
            said.append(f"last status {label(m)}, failsafe {m.failsafe.value}, "
                        f"{time.monotonic() - status[0].arrival_s:.1f} s ago")
        if motor:
            said.append(f"last motor command armed={motor[0].message.armed}, "
                        f"{time.monotonic() - motor[0].arrival_s:.1f} s ago")
        return "; ".join(said) or "nothing heard from the vehicle"

    # --- the flight ---------------------------------------------------------------------------
    def arm_and_fly(self, surge: float = 0.6) -> None:
        self.wait_for("imu", lambda _m: True, 0.0, 40.0)  # the driver is up
        self.wait_for("controller_status", lambda _m: True, 0.0, 40.0)
        self.surge, self.arm = 0.0, True
        start = time.monotonic()
        self.wait_for("motor_command", lambda m: m.armed, start)
        self.arm = False
        self.surge = surge
        self.wait_for("motor_command", thrusting, time.monotonic())

    def hold_neutral_while_deflected(self, commands: int = 100, surge: float = 0.6) -> int:
        """Keep a stick deflected for `commands` motor commands (1 s at the 100 Hz IMU rate);
        every one must be neutral. Returns how many were seen (the controller kept answering)."""
        self.surge = surge
        start = time.monotonic()
        seen = self.wait_count("motor_command", commands, start)
        commands_seen = seen
        bad = [r.message for r in commands_seen if not neutral(r.message)]
        assert not bad, f"{len(bad)} thrusting commands before the sticks were centred"
        return len(commands_seen)

    def recover_by_centring(self) -> float:
        """Centre the sticks: the flight resumes (the failsafe ends); returns the time it took."""
        self.surge = 0.0
        start = time.monotonic()
        armed = self.wait_for("controller_status", lambda m: m.motors_live, start, 10.0)
        self.surge = 0.6
        self.wait_for("motor_command", thrusting, time.monotonic(), 10.0)
        return armed.arrival_s - start


def neutral(m: Any) -> bool:
    """Every motor at zero (disarmed, or armed in failsafe: the driver applies zero either way)."""
    return all(v == 0.0 for v in m.throttle_norm)


def thrusting(m: Any) -> bool:
    return m.armed and sum(m.throttle_norm[:4]) > 0.2


class Child:
    """A `blimp` service process whose output goes to a file (no pipe to fill)."""

    def __init__(self, name: str, argv: list[str], log_dir: Path) -> None:
        self.name = name
        self.log_path = log_dir / f"{name}-{time.monotonic_ns()}.log"
        self._file = self.log_path.open("w")
        self.proc = subprocess.Popen(argv, stdout=self._file, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=REPO, env=env(),
                                     start_new_session=True)

    def signal(self, sig: int) -> None:
        os.killpg(self.proc.pid, sig)

    def kill(self) -> None:
        if self._file.closed:
            return
        if self.proc.poll() is None:
            with suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
        with suppress(subprocess.TimeoutExpired):
            self.proc.wait(5)
        self._file.close()

    def output(self) -> str:
        self._file.flush()
        return self.log_path.read_text()


@dataclass
class Flight:
    ground: Ground
    vehicle_id: str
    ports: dict[str, int]
    log_dir: Path
    children: dict[str, Child] = field(default_factory=dict)
    router: bool = False

    def zenoh_args(self, name: str) -> list[str]:
        if self.router:
            return ["--zenoh-mode", "client", "--connect", f"tcp/127.0.0.1:{self.ports['router']}"]
        args = ["--listen", f"tcp/127.0.0.1:{self.ports[name]}"]
        for other in ("ground", "driver", "controller"):
            if other != name:
                args += ["--connect", f"tcp/127.0.0.1:{self.ports[other]}"]
        return args

    def start(self, name: str, *extra: str) -> Child:
        argv = [*BLIMP, name, "--vehicle-id", self.vehicle_id, *self.zenoh_args(name), *extra]
        if name == "driver":
            argv += ["--backend", "sim"]
        return self._add(Child(name, argv, self.log_dir))

    def _add(self, child: Child) -> Child:
        old = self.children.get(child.name)
        if old is not None:
            old.kill()  # a restart: the old process is gone (or is made so) and its log closed
        self.children[child.name] = child
        return child

    def start_router(self) -> Child:
        argv = [*BLIMP, "router", "--vehicle-id", "ground",
                "--listen", f"tcp/127.0.0.1:{self.ports['router']}"]
        return self._add(Child("router", argv, self.log_dir))


@contextmanager
def flight(tmp_path: Path, vehicle_id: str, *, router: bool = False,
           controller_args: tuple[str, ...] = (),
           ground_ingress_limits: tuple[tuple[str, float], ...] = ()) -> Iterator[Flight]:
    ports = {name: free_port() for name in ("ground", "driver", "controller", "router")}
    if router:
        ground_settings = ZenohSettings(mode="client",
                                        connect=(f"tcp/127.0.0.1:{ports['router']}",),
                                        extra_json5={"connect/timeout_ms": "-1"})
    else:
        ground_settings = ZenohSettings(listen=(f"tcp/127.0.0.1:{ports['ground']}",),
                                        ingress_limits=ground_ingress_limits)
    f = Flight(Ground(None), vehicle_id, ports, tmp_path, router=router)  # type: ignore[arg-type]
    if router:
        router_proc = f.start_router()
        # the ground's client needs the router up to open
        wait_listening(ports["router"], proc=router_proc.proc)
    try:
        with ZenohBus(build_config(ground_settings), vehicle_id) as bus:
            f.ground.bus = bus
            f.ground.start()
            f.start("controller", *controller_args)
            f.start("driver")
            try:
                yield f
            finally:
                f.ground.stop()
                for child in f.children.values():
                    child.kill()
    finally:
        for child in f.children.values():
            child.kill()
