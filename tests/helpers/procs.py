"""Test helpers that start real processes: always with a hard timeout, always cleaned up."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BLIMP = [sys.executable, "-m", "services.cli"]


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONUNBUFFERED": "1", "RERUN_ANALYTICS": "0"}


def run_blimp(
    *args: str, timeout_s: float = 60.0, cwd: Path | None = None
) -> subprocess.CompletedProcess[str]:
    """Run `blimp ARGS` to completion; a hang raises TimeoutExpired (the process is killed)."""
    return subprocess.run(
        [*BLIMP, *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=cwd or REPO,
        env=env(),
        stdin=subprocess.DEVNULL,
    )


@contextmanager
def spawn(*argv: str, cwd: Path | None = None) -> Iterator[subprocess.Popen[str]]:
    """Start a process in its own session; on exit it and its children are killed."""
    proc = subprocess.Popen(
        list(argv),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=cwd or REPO,
        env=env(),
        start_new_session=True,
        stdin=subprocess.DEVNULL,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            with suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        with suppress(subprocess.TimeoutExpired):
            proc.communicate(timeout=5)


def free_port() -> int:
    from services.sim import free_tcp_port

    return free_tcp_port()


def wait_listening(port: int, host: str = "127.0.0.1", proc: subprocess.Popen[str] | None = None,
                   timeout_s: float = 30.0) -> None:
    """Until something accepts TCP connections on host:port (a router is up: a zenoh client
    started before it gives up at once); fails at once if `proc`, the listener, exited."""
    deadline = time.monotonic() + timeout_s
    while True:
        assert proc is None or proc.poll() is None, f"the listener exited {proc.returncode}"
        with suppress(OSError), socket.create_connection((host, port), timeout=0.5):
            return
        assert time.monotonic() < deadline, f"nothing listens on {host}:{port} after {timeout_s} s"
        time.sleep(0.05)
