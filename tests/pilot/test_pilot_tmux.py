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
               "--set exit_when_done=true "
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
        _tmux("send-keys", "-t", session, "C-d")  # input ends: the pilot exits, tmux closes
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and session in _tmux("ls"):
            time.sleep(0.3)
        assert session not in _tmux("ls")
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True, timeout=10)
