"""Test helpers that start real processes: always with a hard timeout, always cleaned up."""

from __future__ import annotations

import os
import shutil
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
def spawn(*argv: str, cwd: Path | None = None,
          extra_env: dict[str, str] | None = None) -> Iterator[subprocess.Popen[str]]:
    """Start a process in its own session; on exit it and its children are killed."""
    proc = subprocess.Popen(
        list(argv),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=cwd or REPO,
        env={**env(), **(extra_env or {})},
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


def descendants(pid: int) -> dict[int, str]:
    """Every live descendant of `pid` (children, theirs, ...) with its command line, read from
    /proc/PID/task/*/children: the processes this test started, never others of the machine."""
    found: dict[int, str] = {}
    todo = [pid]
    while todo:
        parent = todo.pop()
        for children in Path(f"/proc/{parent}/task").glob("*/children"):
            with suppress(OSError):
                for child in map(int, children.read_text().split()):
                    with suppress(OSError):
                        cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
                        found[child] = cmdline.replace(b"\0", b" ").decode(errors="replace")
                        todo.append(child)
    return found


def alive(pid: int) -> bool:
    """True while `pid` runs (a zombie, exited but not yet reaped, counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _names(cmdline: str, word: str) -> bool:
    """`python -m services.cli WORD ...` is the service WORD (a driver's `--wait-for pilot` is
    not the pilot); any other program names WORD if it has it as an argument."""
    argv = cmdline.split()
    if "services.cli" in argv:
        i = argv.index("services.cli")
        return i + 1 < len(argv) and argv[i + 1] == word
    return word in argv


def wait_descendants(proc: subprocess.Popen[str], *words: str,
                     timeout_s: float = 60.0) -> dict[str, int]:
    """Until `proc` has, for each of `words`, a descendant it names (`_names`); returns word ->
    pid. Fails at once if `proc` exits first."""
    deadline = time.monotonic() + timeout_s
    while True:
        assert proc.poll() is None, f"exited {proc.returncode} before its children appeared"
        tree = descendants(proc.pid)
        pids = {word: pid for word in words for pid, cmdline in sorted(tree.items())
                if _names(cmdline, word)}
        if len(pids) == len(words):
            return pids
        assert time.monotonic() < deadline, (
            f"no child {sorted(set(words) - set(pids))} of pid {proc.pid} after {timeout_s} s: "
            f"{sorted(tree.values())}")
        time.sleep(0.05)


def tracked_copy(dest: Path) -> Path:
    """The repository's files as `git clone` gives them (tracked, or untracked and not ignored),
    with the work tree's content and modes (so an edit is tested before it is committed, and a
    build in the copy leaves nothing behind in the checkout). Returns `dest`."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO, capture_output=True, check=True, timeout=60).stdout
    for name in filter(None, listed.decode().split("\0")):
        source = REPO / name
        if not source.is_symlink() and not source.is_file():
            continue  # deleted in the work tree, not yet in the index
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if source.is_symlink():
            target.symlink_to(os.readlink(source))
        else:
            shutil.copy2(source, target)
    return dest
