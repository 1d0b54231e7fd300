"""Real service processes for the benches, in the two topologies users run.

- `peers`: as `blimp sim`: every process listens on its own loopback port and connects to every
  other's, no router, multicast off.
- `router`: as `docker compose`: a `blimp router` process, every other process a client of it.

The bench's own session takes part like any other process. Children get their own process group
and are stopped with SIGTERM (then SIGKILL after a timeout); nothing outlives the bench.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from services.common.zenoh_config import ZenohSettings
from services.sim import free_tcp_port

Topology = Literal["peers", "router"]
TOPOLOGIES: tuple[Topology, ...] = ("peers", "router")
BLIMP = [sys.executable, "-m", "services.cli"]
REPO = Path(__file__).resolve().parents[2]


def child_env() -> dict[str, str]:
    """The environment of a child process: unbuffered output, no Rerun analytics."""
    return {**os.environ, "PYTHONUNBUFFERED": "1", "RERUN_ANALYTICS": "0"}


@dataclass
class Endpoints:
    """Who listens where, and what each participant connects to."""

    topology: Topology
    names: tuple[str, ...]
    ports: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        listeners = ("router",) if self.topology == "router" else self.names
        self.ports = {name: free_tcp_port() for name in listeners}

    def endpoint(self, name: str) -> str:
        return f"tcp/127.0.0.1:{self.ports[name]}"

    def args(self, name: str, mode_flag: str = "--zenoh-mode") -> list[str]:
        """CLI flags of participant `name`: a `blimp` service, or the raw echo
        (`mode_flag="--mode"`)."""
        if self.topology == "router":
            return [mode_flag, "client", "--connect", self.endpoint("router")]
        out = ["--listen", self.endpoint(name)]
        for other in self.names:
            if other != name:
                out += ["--connect", self.endpoint(other)]
        return out

    def settings(self, name: str) -> ZenohSettings:
        """The same, for a session opened in this process."""
        if self.topology == "router":
            return ZenohSettings(mode="client", connect=(self.endpoint("router"),))
        return ZenohSettings(listen=(self.endpoint(name),),
                             connect=tuple(self.endpoint(o) for o in self.names if o != name))


class Children:
    """Started processes, stopped in reverse order on exit."""

    def __init__(self) -> None:
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: list[Any] = []
        self._outputs: dict[str, Any] = {}

    def __enter__(self) -> Children:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()

    def start(self, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
        out = tempfile.TemporaryFile()  # noqa: SIM115 - closed in stop_all
        self._logs.append(out)
        self._outputs[name] = out
        proc = subprocess.Popen(
            argv, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,  # type: ignore[arg-type]
            start_new_session=True, cwd=REPO,
            env=child_env())
        self.procs[name] = proc
        return proc

    def start_blimp(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        return self.start(name, [*BLIMP, *args])

    def check_alive(self) -> None:
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                raise RuntimeError(f"{name} exited early with status {proc.returncode}: "
                                   f"{self.last_line(name)}")

    def last_line(self, name: str) -> str:
        """The child's last line of output (its error, when it failed)."""
        out = self._outputs.get(name)
        if out is None:
            return ""
        out.seek(0)
        lines = out.read().decode(errors="replace").strip().splitlines()
        return lines[-1][:300] if lines else "(no output)"

    def stop(self, name: str, timeout_s: float = 5.0) -> int | None:
        proc = self.procs.pop(name)
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5.0)
        return proc.returncode

    def stop_all(self) -> None:
        for name in reversed(list(self.procs)):
            self.stop(name)
        for f in self._logs:
            f.close()
        self._logs.clear()


def wait_for_port(port: int, timeout_s: float = 30.0) -> None:
    """Until something accepts TCP connections on 127.0.0.1:port (a loaded machine may take
    seconds to start a router; a zenoh client with no router up fails at once)."""
    import socket

    deadline = time.monotonic() + timeout_s
    while True:
        with socket.socket() as s:
            s.settimeout(0.5)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        if time.monotonic() > deadline:
            raise RuntimeError(f"nothing listens on port {port} after {timeout_s:.0f} s")
        time.sleep(0.05)
