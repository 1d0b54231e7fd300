"""Each fault over real Zenoh processes (`blimp driver --backend sim`, `blimp controller`, this
process as the ground station): its detection, the reaction (neutral motors, the failsafe in
the status), and the recovery rule (neutral holds while a stick is deflected; centring resumes).

Detection times are printed (`pytest -s -k faults | grep FAULT`) for the README's fault table;
they are measured here, under whatever load the machine has, and never asserted on.
"""

from __future__ import annotations

import re
import signal
import time

import pytest

from schemas.common import FailsafeState
from tests.helpers.vehicle_state import in_failsafe
from tests.safety.rig import flight, neutral

pytestmark = [pytest.mark.zenoh]


def report(fault: str, seconds: float, what: str) -> None:
    print(f"FAULT-TIME {fault}: {seconds * 1000:.0f} ms ({what})")


def failsafe_status(cause: FailsafeState):  # noqa: ANN201
    return lambda s: in_failsafe(s) and s.failsafe is cause


@pytest.mark.timeout(90)
def test_pilot_loss(tmp_path):
    with flight(tmp_path, "fpilot") as f:
        g = f.ground
        g.arm_and_fly()
        g.publishing = False
        t0 = time.monotonic()
        lost = g.wait_for("controller_status", failsafe_status(FailsafeState.PILOT_LOST), t0)
        report("pilot loss", lost.arrival_s - t0,
               "pilot stopped (its last command 0-20 ms before) -> FAILSAFE status")
        first_neutral = g.wait_for("motor_command", neutral, t0)
        assert first_neutral.arrival_s <= lost.arrival_s + 0.05
        g.surge = 0.6
        g.publishing = True  # the link is back, the stick still deflected
        g.hold_neutral_while_deflected()
        g.recover_by_centring()


@pytest.mark.timeout(90)
def test_imu_loss_driver_stopped(tmp_path):
    with flight(tmp_path, "fstop") as f:
        g = f.ground
        g.arm_and_fly()
        last_imu = g.since("imu", 0.0)[-1].arrival_s
        f.children["driver"].signal(signal.SIGSTOP)
        t0 = time.monotonic()
        lost = g.wait_for("controller_status", failsafe_status(FailsafeState.IMU_LOST), t0)
        report("IMU loss (driver SIGSTOP)", lost.arrival_s - max(t0, last_imu),
               "SIGSTOP -> IMU_LOST status")
        # The controller keeps reporting from its own clock while the IMU is silent.
        during = g.wait_count("controller_status", 10, lost.arrival_s + 0.05)
        assert all(s.message.failsafe is FailsafeState.IMU_LOST for s in during)
        f.children["driver"].signal(signal.SIGCONT)
        g.hold_neutral_while_deflected()
        g.recover_by_centring()


@pytest.mark.timeout(120)
def test_imu_loss_driver_killed_then_restarted(tmp_path):
    # A driver restart takes seconds (a new Python process): longer than the 5 s auto-disarm
    # would allow for showing the recovery rule, so the test gives the failsafe 30 s.
    with flight(tmp_path, "fkill", controller_args=("--set", "params.failsafe_disarm_s=30")) as f:
        g = f.ground
        g.arm_and_fly()
        old_session = g.since("imu", 0.0)[-1].message.header.session
        f.children["driver"].signal(signal.SIGKILL)
        t0 = time.monotonic()
        lost = g.wait_for("controller_status", failsafe_status(FailsafeState.IMU_LOST), t0)
        report("IMU loss (driver SIGKILL)", lost.arrival_s - t0, "SIGKILL -> IMU_LOST status")
        f.children["driver"].kill()
        restart = time.monotonic()
        f.start("driver")
        first = g.wait_for("imu", lambda m: m.header.session != old_session, restart, 40.0)
        stamp = first.message.header.stamp_s
        # (statuses and samples are recorded on different threads: search from just before)
        stepped = g.wait_for("controller_status",
                             lambda s: abs(s.header.stamp_s - stamp) < 1e-9, restart)
        report("driver restart", stepped.message.step_latency_s,
               "the controller stepped on the new session's first sample; that step's latency")
        assert in_failsafe(stepped.message) and stepped.message.throttle_norm == (0.0,) * 6
        g.hold_neutral_while_deflected()
        g.recover_by_centring()
        out = f.children["controller"].output()
        assert "new session" in out and "new time base" in out


@pytest.mark.timeout(90)
def test_controller_killed(tmp_path):
    with flight(tmp_path, "fctl") as f:
        g = f.ground
        g.arm_and_fly(surge=0.8)
        # the motors spin up (their lag): the sim's thrust is there to be cut
        g.wait_for("sim_truth", lambda m: sum(m.thrust_n) > 0.05, time.monotonic())
        old_session = g.since("motor_command", 0.0)[-1].message.header.session
        f.children["controller"].signal(signal.SIGKILL)
        t0 = time.monotonic()
        before = g.since("sim_truth", t0 - 0.2)
        thrust0 = sum(before[-1].message.thrust_n)
        assert thrust0 > 0.02

        def low(m) -> bool:  # noqa: ANN001
            return sum(m.thrust_n) < 0.1 * thrust0

        dropped = g.wait_for("sim_truth", low, t0)
        falling = g.wait_for("sim_truth", lambda m: sum(m.thrust_n) < 0.9 * thrust0, t0)
        report("controller SIGKILL", falling.arrival_s - t0,
               "SIGKILL -> the sim's thrust below 90 %: the driver's neutral + ~5 ms of motor lag")
        report("controller SIGKILL (10 %)", dropped.arrival_s - t0,
               "SIGKILL -> thrust below 10 % (includes ~0.12 s of the 0.05 s motor lag)")
        held = g.wait_count("sim_truth", 100, dropped.arrival_s)  # 1 s of the sim's truth
        assert all(sum(r.message.thrust_n) < 0.1 * thrust0 for r in held), "neutral holds"
        # A new controller starts DISARMED: it never flies the old deflection.
        f.start("controller")
        first_new = g.wait_for("motor_command", lambda m: m.header.session != old_session, t0,
                               40.0)
        new = [r.message for r in g.wait_count(
            "motor_command", 100, first_new.arrival_s,
            lambda m: m.header.session != old_session)]  # its first second
        assert all(not m.armed for m in new)


@pytest.mark.timeout(150)
def test_router_restart_always_fails_safe(tmp_path):
    """Everything through one router, killed and restarted with the stick deflected: every trial
    must fail safe and wait for centred sticks (the race of issue 10: 4 of 6 resumed thrust)."""
    # Each outage plus the hold lasts seconds on a loaded machine: give the failsafe 30 s before
    # it disarms, so every trial shows the centring rule rather than a disarm.
    with flight(tmp_path, "frouter", router=True,
                controller_args=("--set", "params.failsafe_disarm_s=30")) as f:
        g = f.ground
        g.arm_and_fly()
        for trial in range(3):
            f.children["router"].kill()
            down = time.monotonic()
            time.sleep(1.0)  # the fault itself: one second without a router (no waiting on it)
            f.start_router()
            first = g.wait_for("motor_command", lambda _m: True, time.monotonic(), 30.0)
            assert neutral(first.message), f"trial {trial}: thrust at once after the restart"
            report(f"router restart {trial}", first.arrival_s - down,
                   "router killed -> first (neutral) motor command seen after it is back")
            g.hold_neutral_while_deflected()
            g.recover_by_centring()
        out = f.children["controller"].output()
        detections = [float(x) for x in re.findall(r"IMU lost \([^;]+; ([0-9.]+)s", out)]
        assert len(detections) >= 3, out[-3000:]
        report("router restart: controller's own detection", max(detections),
               "last IMU sample -> IMU_LOST, worst of the trials (the controller's log)")
