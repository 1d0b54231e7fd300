"""`blimp pilot --input keyboard` in a real terminal (tmux): keys in, the UI's bars out."""

from __future__ import annotations

import shutil
import subprocess
import time
import uuid
from pathlib import Path

import pytest

from services.sim import free_tcp_port as free_port

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


def _tmux(*args: str) -> str:
    return subprocess.run(["tmux", *args], capture_output=True, text=True, timeout=10).stdout


def _wait_for(session: str, text: str, deadline_s: float = 60.0) -> str:
    deadline = time.monotonic() + deadline_s
    screen = ""
    while time.monotonic() < deadline:
        screen = _tmux("capture-pane", "-p", "-t", session)
        if text in screen:
            return screen
        time.sleep(0.3)
    raise AssertionError(f"{text!r} never appeared:\n{screen}")


@pytest.mark.timeout(120)
def test_keys_latch_the_sticks_and_the_ui_shows_them():
    import sys

    session = f"blimp-{uuid.uuid4().hex[:8]}"
    port = free_port()
    command = (f"cd {REPO} && BLIMP_RUNTIME_DIR=/nonexistent-{session} {sys.executable} -m "
               "services.cli pilot --input keyboard --vehicle-id tmuxpilot "
               f"--listen tcp/127.0.0.1:{port} 2>/dev/null")
    subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "30",
                    command], check=True, timeout=10)
    try:
        screen = _wait_for(session, "blimp keyboard pilot")
        assert "no vehicle status yet" in screen and "space centre all" in screen
        _tmux("send-keys", "-t", session, "w", "w", "a")
        screen = _wait_for(session, "+0.50")
        surge = next(line for line in screen.splitlines() if "surge" in line and "[" in line)
        assert "+0.50" in surge and "█" in surge
        yaw = next(line for line in screen.splitlines() if " yaw [" in line)
        assert "-0.25" in yaw
        _tmux("send-keys", "-t", session, "Space")
        screen = _wait_for(session, "surge [")
        deadline = time.monotonic() + 30
        while "+0.50" in screen and time.monotonic() < deadline:
            time.sleep(0.3)
            screen = _tmux("capture-pane", "-p", "-t", session)
        assert "+0.50" not in screen, screen  # centred
        # Ctrl-D quits a standalone pilot (no exit_when_done given): it exits, tmux closes
        _tmux("send-keys", "-t", session, "C-d")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and session in _tmux("ls"):
            time.sleep(0.3)
        assert session not in _tmux("ls")
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True, timeout=10)


@pytest.mark.zenoh
@pytest.mark.timeout(150)
def test_the_ui_says_another_pilot_holds_the_vehicle_and_when_the_vehicle_is_gone(tmp_path):
    """A standalone keyboard pilot joins a `blimp sim` whose scripted pilot has armed the
    vehicle: the UI says its own commands are ignored; the sim is killed: the UI says the link
    is lost and shows the vehicle's last state as history, not as the present."""
    import os
    import signal
    import sys

    from tests.helpers.procs import BLIMP, spawn

    session = f"blimp-{uuid.uuid4().hex[:8]}"
    runtime_dir = tmp_path / "runtime"
    with spawn(*BLIMP, "sim", "--vehicle-id", "heldpilot", "--no-telemetry", "--hold",
               "--duration", "120", extra_env={"BLIMP_RUNTIME_DIR": str(runtime_dir)}) as sim:
        deadline = time.monotonic() + 60
        while not (runtime_dir / "heldpilot.json").exists():  # the session is announced
            assert sim.poll() is None, sim.communicate(timeout=5)[0]
            assert time.monotonic() < deadline, "no session file within 60 s"
            time.sleep(0.1)
        command = (f"cd {REPO} && BLIMP_RUNTIME_DIR={runtime_dir} {sys.executable} -m "
                   "services.cli pilot --input keyboard --vehicle-id heldpilot 2>/dev/null")
        subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "30",
                        command], check=True, timeout=10)
        try:
            screen = _wait_for(session, "ANOTHER PILOT HOLDS")
            flat = " ".join(screen.replace("│", " ").split())  # the panel wraps long lines
            assert "your commands are ignored" in flat and "link ok" in flat, screen
            os.killpg(sim.pid, signal.SIGKILL)  # the vehicle vanishes: no last status
            screen = _wait_for(session, "LINK LOST")
            assert "? (last " in screen and "link ok" not in screen, screen
        finally:
            subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True,
                           timeout=10)
