"""A stop that always works, over real Zenoh processes.

`blimp driver --backend sim` and `blimp controller` are child processes; this process is pilot A
(flying, bound to the vehicle); a second ground station is another process
(tests/safety/stop_station.py, and the `blimp stop` command). The controller must honour the
second station's stop although pilot A holds the vehicle: neutral, disarmed motor commands at
the stop's arrival, the status naming who stopped it, and pilot A's continued commands never
re-arming it.

Time to neutral (the stop's put in the second station -> the first neutral motor command seen
here) is printed for each trial (`pytest -s tests/safety/test_stop.py | grep STOP-TIME`), never
asserted: speed targets are `blimp bench`'s.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

import pytest

from tests.helpers.procs import BLIMP, REPO, env, run_blimp, spawn
from tests.safety.rig import flight, neutral, thrusting

pytestmark = [pytest.mark.zenoh]
TRIALS = 20


class Station:
    """The second ground station's process, driven line by line."""

    def __init__(self, vehicle: str, endpoints: list[str]) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.safety.stop_station", vehicle, *endpoints],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=REPO, env=env(), start_new_session=True)

    def line(self) -> str:
        assert self.proc.stdout is not None
        out = self.proc.stdout.readline()
        assert out, "the second station exited"
        return out.strip()

    def wait_ready(self) -> None:
        while (line := self.line()) != "READY":
            assert line != "NO-STATUS", "the second station heard no controller"

    def send(self, action: str = "disarm") -> float:
        assert self.proc.stdin is not None
        self.proc.stdin.write(action + "\n")
        self.proc.stdin.flush()
        line = self.line()
        assert line.startswith("SENT "), line
        return float(line.split()[1])

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        if self.proc.stdout:
            self.proc.stdout.close()


def rearm(g, surge: float = 0.6) -> None:  # noqa: ANN001
    """Pilot A presses arm again (sticks centred), then flies."""
    g.surge, g.arm = 0.0, False
    g.seen()  # the release must be seen for the next press to be an edge
    g.arm = True
    g.wait_for("controller_status", lambda s: s.motors_live, time.monotonic())
    g.arm = False
    g.surge = surge
    g.wait_for("motor_command", thrusting, time.monotonic())


@pytest.mark.timeout(300)
def test_a_second_station_stops_the_vehicle_pilot_a_flies(tmp_path):
    with flight(tmp_path, "fstop2") as f:
        g = f.ground
        g.arm_and_fly()
        station = Station("fstop2", [f"tcp/127.0.0.1:{f.ports['controller']}"])
        try:
            station.wait_ready()
            times, step_latencies = [], []
            for trial in range(TRIALS):
                if trial:
                    rearm(g)
                sent = station.send()
                first = g.wait_for("motor_command", neutral, sent)
                stopped = g.wait_for("controller_status", lambda s: not s.armed, sent)
                assert stopped.message.stop and "by stop" in stopped.message.stop
                assert "second station" in stopped.message.stop
                times.append(first.arrival_s - sent)
                step_latencies.append(stopped.message.step_latency_s or 0.0)
                print(f"STOP-TIME trial {trial}: {times[-1] * 1000:.1f} ms to the first neutral "
                      f"motor command (controller: {step_latencies[-1] * 1000:.2f} ms from the "
                      f"stop's arrival to its output)")
                # Pilot A keeps flying its deflected stick: the vehicle stays disarmed.
                # 30 motor commands (0.3 s at the 100 Hz IMU rate), every one of them neutral.
                later = g.wait_count("motor_command", 30, time.monotonic())
                assert all(neutral(r.message) for r in later)
            print(f"STOP-TIME {TRIALS} trials: median {statistics.median(times) * 1000:.1f} ms, "
                  f"max {max(times) * 1000:.1f} ms, min {min(times) * 1000:.1f} ms")
        finally:
            station.close()
        out = f.children["controller"].output()
        assert out.count("STOP (disarm) by stop") == TRIALS, out[-2000:]


@pytest.mark.timeout(180)
def test_a_second_pilots_disarm_button_is_a_stop_while_pilot_a_holds_the_vehicle(tmp_path):
    """The pilot service end to end: a second `blimp pilot` whose script presses disarm (the
    keyboard's `!` and the joystick's stop button are the same disarm) sends a StopCommand; its
    sticks are ignored (pilot A holds the vehicle) but the stop is honoured."""
    script = tmp_path / "second.txt"
    script.write_text("0.0 0 0 0 0\n1.0 0 0 0 0 disarm\n1.5 neutral\n2.5 end\n")
    with flight(tmp_path, "fstopp") as f:
        g = f.ground
        g.arm_and_fly()
        start = time.monotonic()
        with spawn(*BLIMP, "pilot", "--vehicle-id", "fstopp", "--input", f"script:{script}",
                   "--connect", f"tcp/127.0.0.1:{f.ports['controller']}",
                   "--set", "exit_when_done=true") as second:
            stopped = g.wait_for("controller_status", lambda s: not s.armed, start,
                                 timeout_s=90.0)
            # the status names the stop's sender (the second pilot's session) and its reason
            assert stopped.message.stop and "by pilot" in stopped.message.stop
            assert "emergency-stop button" in stopped.message.stop, stopped.message.stop
            # Pilot A keeps its deflected stick: 30 motor commands later, all neutral.
            later = g.wait_count("motor_command", 30, time.monotonic())
            assert all(neutral(r.message) for r in later)
            out, _ = second.communicate(timeout=60)
        assert second.returncode == 0, out[-2000:]
        controller = f.children["controller"].output()
        assert "STOP (disarm)" in controller, controller[-2000:]


@pytest.mark.timeout(180)
def test_blimp_stop_terminates_and_the_vehicle_refuses_to_rearm(tmp_path):
    with flight(tmp_path, "fterm") as f:
        g = f.ground
        g.arm_and_fly()
        start = time.monotonic()
        done = run_blimp("stop", "--vehicle-id", "fterm", "--terminate", "--reason", "test end",
                         "--connect", f"tcp/127.0.0.1:{f.ports['controller']}", timeout_s=90)
        assert done.returncode == 0, done.stdout + done.stderr
        assert "disarmed" in done.stdout and "terminate by stop" in done.stdout
        g.wait_for("motor_command", neutral, start)
        # Pilot A tries to arm again: refused (flight termination is latched until a restart).
        g.surge, g.arm = 0.0, False
        g.seen()  # released, so the press is an edge
        g.arm = True
        pressed = time.monotonic()
        g.seen(100)  # the press, and a second of the controller's steps after it
        assert all(not r.message.armed for r in g.since("controller_status", pressed))
        g.arm = False


@pytest.mark.timeout(60)
def test_blimp_stop_with_nobody_answering_says_so(tmp_path):
    from tests.helpers.procs import free_port

    done = run_blimp("stop", "--vehicle-id", "nobody", "--timeout-s", "1",
                     "--connect", f"tcp/127.0.0.1:{free_port()}", timeout_s=50)
    assert done.returncode == 1 and "error:" in done.stderr and "Traceback" not in done.stderr
    bad = run_blimp("stop", "--reason", "x" * 200, timeout_s=50)
    assert bad.returncode == 2 and "--reason" in bad.stderr and "Traceback" not in bad.stderr


def test_the_stop_cli_is_in_the_command_table():
    assert "stop" in subprocess.run([*BLIMP, "--help"], capture_output=True, text=True,
                                    cwd=REPO, env=env(), timeout=60).stdout
