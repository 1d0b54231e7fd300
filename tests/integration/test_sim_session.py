"""`blimp sim` end to end: four processes over real Zenoh, observed by a separate subscriber."""

from __future__ import annotations

import os
import signal

import pytest

from tests.helpers.procs import BLIMP, alive, descendants, spawn, wait_descendants
from tests.helpers.recorder import record_sim

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]


def _increasing(seqs: list[int]) -> bool:
    return all(b > a for a, b in zip(seqs, seqs[1:], strict=False))


@pytest.mark.timeout(90)
def test_sim_flows_and_responds_to_the_script(tmp_path):
    rec = record_sim("itest", "--duration", "15", "--no-telemetry", timeout_s=60)
    pilots, imus = rec.get("pilot_command"), rec.get("imu")
    motors, statuses = rec.get("motor_command"), rec.get("controller_status")
    beats = rec.get("heartbeat")
    counts = (len(pilots), len(imus), len(motors), len(statuses))
    # The flight starts once every service is up (a few seconds on a loaded machine).
    assert min(counts) > 200, counts
    for series in (pilots, imus, motors, statuses):
        assert _increasing([m.header.seq for m in series])
    assert {b.service for b in beats} >= {"driver", "controller", "pilot"}
    # The script arms and pushes surge forward: motors respond, then go neutral at the end.
    surging = [p for p in pilots if p.surge_norm > 0.3]
    assert surging, "the default script commands forward surge"
    armed_forward = [m for m in motors if m.armed and m.throttle_norm[0] + m.throttle_norm[1] > 0.3]
    assert armed_forward, "motor commands responded to the scripted surge"
    assert any(s.armed for s in statuses)
    assert not motors[-1].armed or sum(motors[-1].throttle_norm) == 0.0


@pytest.mark.timeout(90)
@pytest.mark.parametrize("victim", ["controller", "driver", "pilot"])
def test_killing_a_child_stops_the_rest(victim):
    with spawn(*BLIMP, "sim", "--duration", "60", "--vehicle-id", "kill", "--no-telemetry") as proc:
        # The session's own children, found by pid (never by name across the machine), once
        # all three are up.
        pids = wait_descendants(proc, "driver", "controller", "pilot")
        tree = descendants(proc.pid)
        os.kill(pids[victim], signal.SIGKILL)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode != 0, out
    assert f"{victim} exited with code -9" in out
    left = {pid: cmdline for pid, cmdline in tree.items() if alive(pid)}
    assert left == {}, f"orphan processes left behind: {left}"


@pytest.mark.timeout(120)
@pytest.mark.parametrize("hold", [False, True])
def test_duration_is_a_cap_and_hold_keeps_the_session_after_the_script(tmp_path, hold):
    """`--duration` caps a session that its pilot's script would end anyway; `--hold` keeps it
    up after the script, until that cap (the README's MAVProxy recipe needs the session to
    last)."""
    script = tmp_path / "short.txt"
    script.write_text("0.0 neutral\n0.5 end\n")
    argv = [*BLIMP, "sim", "--duration", "8", "--vehicle-id", f"hold{int(hold)}",
            "--no-telemetry", "--pilot", f"script:{script}", *(["--hold"] if hold else [])]
    with spawn(*argv) as proc:
        out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 0, out
    summary = [line for line in out.splitlines() if "ended ok" in line]
    assert summary, out
    if hold:
        assert "holding the session (--hold) until --duration 8 s" in out, out
        assert "ended ok: duration reached" in summary[0], summary
    else:
        assert "ended ok: pilot's task done" in summary[0], summary


@pytest.mark.timeout(120)
def test_a_recorded_session_prints_no_rerun_warning(tmp_path):
    """Telemetry writes its file without a footer on purpose: Rerun's warning about that choice
    is not shown on every session (the one line is filtered, nothing else)."""
    rrd = tmp_path / "quiet.rrd"
    with spawn(*BLIMP, "sim", "--lockstep", "--duration", "2", "--vehicle-id", "quiet",
               "--save", str(rrd)) as proc:
        out, _ = proc.communicate(timeout=100)
    assert proc.returncode == 0, out
    assert rrd.is_file() and rrd.stat().st_size > 0
    assert "write_footer" not in out and " WARN" not in out, out
