"""One failsafe rule, reported as it is, over real Zenoh processes.

In failsafe the vehicle is armed with its motors neutral, and every status says so, until the
bound pilot recovers with centred sticks within `failsafe_disarm_s`; after that it is disarmed,
and only an arm edge with centred sticks arms it again: neither centred sticks nor a mode
command do (issue 20: a mode command alone re-armed it).
"""

from __future__ import annotations

import time

import pytest

from schemas.common import FailsafeState, Mode
from tests.safety.rig import flight, neutral

pytestmark = [pytest.mark.zenoh]


def _heard_pilot(g, after_s: float):  # noqa: ANN001, ANN202
    """The first status after `after_s` that shows the controller has the pilot back (a fresh
    command, 0.1 s old at most, after a silence of a second or more)."""
    return g.wait_for("controller_status",
                      lambda s: s.pilot_age_s is not None and s.pilot_age_s < 0.1, after_s)


def _statuses_between(g, t0: float, t1: float) -> list:  # noqa: ANN001
    return [r.message for r in g.since("controller_status", t0) if r.arrival_s < t1]


@pytest.mark.timeout(120)
def test_failsafe_is_armed_neutral_and_recovers_with_centred_sticks(tmp_path):
    with flight(tmp_path, "frule1", controller_args=("--set", "params.failsafe_disarm_s=20")) as f:
        g = f.ground
        g.arm_and_fly()
        g.publishing = False
        t0 = time.monotonic()
        lost = g.wait_for("controller_status",
                          lambda s: s.failsafe is FailsafeState.PILOT_LOST, t0)
        # A second without the pilot, counted in the controller's statuses (one per IMU sample,
        # 100 Hz), not in the test's sleeping.
        g.wait_count("controller_status", 100, lost.arrival_s)
        g.surge, g.publishing = 0.6, True  # back with the stick deflected: the failsafe holds
        back = _heard_pilot(g, time.monotonic())
        g.wait_count("controller_status", 50, back.arrival_s)  # half a second of it
        held = _statuses_between(g, lost.arrival_s, time.monotonic())
        assert len(held) > 20
        for s in held:  # every status in the failsafe: armed, a cause, neutral motors
            assert s.armed and not s.motors_live and s.failsafe is not FailsafeState.OK
            assert s.throttle_norm == (0.0,) * 6
        assert all(neutral(r.message) and r.message.armed
                   for r in g.since("motor_command", lost.arrival_s + 0.05)
                   if r.arrival_s < time.monotonic() - 0.05)
        g.recover_by_centring()


@pytest.mark.timeout(120)
def test_after_the_disarm_time_only_an_arm_edge_arms(tmp_path):
    with flight(tmp_path, "frule2", controller_args=("--set", "params.failsafe_disarm_s=1")) as f:
        g = f.ground
        g.arm_and_fly()
        g.publishing = False
        t0 = time.monotonic()
        g.wait_for("controller_status", lambda s: s.failsafe is FailsafeState.PILOT_LOST, t0)
        off = g.wait_for("controller_status", lambda s: not s.armed, t0)
        assert off.arrival_s - t0 >= 1.0  # the failsafe lasted its time, armed
        # The pilot returns with centred sticks, then asks for a mode: still disarmed.
        g.surge, g.publishing = 0.0, True
        back = _heard_pilot(g, time.monotonic())
        g.wait_count("controller_status", 50, back.arrival_s)  # centred, half a second
        g.mode_request = Mode.CONTINUOUS
        moded = g.wait_for("controller_status", lambda s: s.flight_mode is Mode.CONTINUOUS,
                           time.monotonic())
        g.wait_count("controller_status", 50, moded.arrival_s)  # the mode held, half a second
        g.mode_request = None
        since = off.arrival_s + 0.05
        assert all(not r.message.armed for r in g.since("controller_status", since))
        assert all(neutral(r.message) for r in g.since("motor_command", since))
        # An arm edge with centred sticks arms, into the mode selected.
        g.arm = True
        armed = g.wait_for("controller_status", lambda s: s.motors_live, time.monotonic())
        assert armed.message.flight_mode is Mode.CONTINUOUS
        g.arm = False
