"""A running `blimp sim` is reachable with no flags, and a finished task ends the session.

The session file goes to a per-test folder (BLIMP_RUNTIME_DIR), as a user's goes to
$XDG_RUNTIME_DIR/blimp; the commands under test get no endpoint flags at all.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import time

import pytest

from tests.helpers.procs import BLIMP, REPO, env

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]


def _env(runtime_dir) -> dict[str, str]:
    return {**env(), "BLIMP_RUNTIME_DIR": str(runtime_dir)}


def _blimp(runtime_dir, *args: str, timeout_s: float = 30) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*BLIMP, *args], capture_output=True, text=True, timeout=timeout_s,
                          cwd=REPO, env=_env(runtime_dir), stdin=subprocess.DEVNULL)


@pytest.mark.timeout(120)
def test_param_get_and_set_reach_a_sim_started_with_no_flags(tmp_path):
    runtime = tmp_path / "rt"
    proc = subprocess.Popen([*BLIMP, "sim", "--no-telemetry"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
                            env=_env(runtime), start_new_session=True,
                            stdin=subprocess.DEVNULL)
    try:
        session_file = runtime / "blimp1.json"
        deadline = time.monotonic() + 60
        got = None
        while time.monotonic() < deadline:
            if session_file.exists():
                got = _blimp(runtime, "param", "get")
                if got.returncode == 0:
                    break
            time.sleep(0.5)
        assert got is not None and got.returncode == 0, got and got.stderr
        assert json.loads(got.stdout)["window.balancing_s"] == pytest.approx(0.1)
        info = json.loads(session_file.read_text())
        assert info["pid"] == proc.pid and info["endpoints"]
        changed = _blimp(runtime, "param", "set", "balancing_s=0.12", "stabilising_s=0.08")
        assert changed.returncode == 0, changed.stderr
        assert json.loads(_blimp(runtime, "param", "get").stdout)["window.balancing_s"] == \
            pytest.approx(0.12)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 2)  # Ctrl-C, as a user stops it
        out, _ = proc.communicate(timeout=30)
    assert "session blimp1: tcp/127.0.0.1:" in out, out
    assert not (runtime / "blimp1.json").exists(), "the session file outlived the session"
    # With the session gone, the same command says so in one line.
    after = _blimp(runtime, "param", "get", timeout_s=30)
    assert after.returncode == 2 and after.stderr.startswith("error: no controller answered")


@pytest.mark.timeout(240)
def test_synthetic_lockstep_session_without_duration_ends_by_itself(tmp_path):
    runtime = tmp_path / "rt"
    result = subprocess.run(
        [*BLIMP, "sim", "--lockstep", "--pilot", "synthetic:1", "--vehicle-id", "ends"],
        capture_output=True, text=True, timeout=200, cwd=tmp_path, env=_env(runtime),
        stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stdout[-3000:]
    summary = [line for line in result.stdout.splitlines() if "session ends ended" in line]
    assert len(summary) == 1, result.stdout[-3000:]
    assert "task done: ring passed" in summary[0] or "gave up" in summary[0], summary
    recorded = re.search(r"recording (runs/ends-\d{8}-\d{6}(-\d+)?\.rrd)", summary[0])
    assert recorded and (tmp_path / recorded.group(1)).is_file(), summary
