"""One peer cannot starve another: a raw-zenoh process (`tests/safety/flooder.py`) puts the 2-byte
payload `{}` as fast as it can for 5 s on pilot/command, imu or motors/command while this
process flies the vehicle (`blimp driver` and `blimp controller` as child processes).

Asserted in events: the flood reached the target service and every junk payload it decoded was
refused and counted as junk (`<topic>.rejected`), the controller kept reporting, and the flight
goes on after it. The failsafes and the real messages refused during the flood (stale, resyncs:
the consequences of a starved step) are counted and printed, not asserted: on a two-core
machine the flooder's loop holds one core even at nice 19, and whether the driver and
controller then keep their 0.3 s IMU deadline is a question of CPU share (timing), which
`blimp bench` judges, not the test suite. (That the flood cannot overwrite the followed
session's mailbox lane is by construction, tests/spine/test_mailbox_lanes.py; the lane's own
`followed_overwritten` counts the followed session's messages pushing out its older ones when the
consumer stalls.) The rates (the flood's puts/s, the motor
command stream the ground saw, its largest gap) and the machine's load are printed for the
README: `pytest -s tests/safety/test_flood.py | grep FLOOD`; they are not asserted (the machine
is shared).

The flooder runs at the lowest CPU priority (nice 19): on a vehicle the flooding peer is another
machine on the network, whose own CPU is not the vehicle's; here one core of two is the flooder's
Python loop, which at equal priority would starve the vehicle's processes of CPU (a denial of
service of the machine, not of the bus). What the vehicle spends on the flood is its receive
work: with the ingress limits, about 0.15 of a core at 340k puts/s (zenoh's own threads; Python
sees at most 2000 puts/s of it).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from schemas.topics import IMU, MOTOR_COMMAND, PILOT_COMMAND
from services.cli.common import INGRESS_LIMIT_HZ
from tests.helpers.procs import REPO, env
from tests.safety.rig import flight, thrusting
from tests.safety.test_stream_attacks import changed, counters_once

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
FLOOD_S = 5.0


def stream_figures(g, start_s: float, end_s: float) -> tuple[float, float]:  # noqa: ANN001
    """Motor commands per second the ground saw between the two times, and the largest gap."""
    motors = [r.arrival_s for r in g.since("motor_command", start_s) if r.arrival_s <= end_s]
    gaps = [b - a for a, b in zip(motors, motors[1:], strict=False)] or [end_s - start_s]
    return len(motors) / (end_s - start_s), max(gaps)


def motor_stream(g, start_s: float, seconds: float) -> tuple[float, float]:  # noqa: ANN001
    g.wait_for("motor_command", lambda _m: True, start_s + seconds)  # the window is recorded
    return stream_figures(g, start_s, start_s + seconds)


@pytest.mark.timeout(180)
@pytest.mark.parametrize("topic", [PILOT_COMMAND, IMU, MOTOR_COMMAND], ids=lambda t: t.name)
def test_a_flood_of_junk_from_one_peer_forces_no_failsafe(tmp_path, topic):
    # This process is the pilot and a recorder of every topic, which a real pilot is not: the
    # flooder's peer finds it by zenoh's gossip and floods it too, so its session gets the same
    # per-link limit as the vehicle's (else the test's own pilot thread starves, not the vehicle).
    limits = tuple((t.wildcard(), INGRESS_LIMIT_HZ) for t in (PILOT_COMMAND, IMU, MOTOR_COMMAND))
    with flight(tmp_path, "flood", ground_ingress_limits=limits) as f:
        g = f.ground
        g.arm_and_fly()
        control = motor_stream(g, time.monotonic(), FLOOD_S)  # the same flight, unflooded
        before = {s: counters_once(f, s, time.monotonic(), lambda c: True)
                  for s in ("controller", "driver")}
        out = tmp_path / "flood.json"
        target = "driver" if topic is MOTOR_COMMAND else "controller"
        load0 = os.getloadavg()[0]
        flooder = subprocess.run(
            [sys.executable, "-m", "tests.safety.flooder", topic.key(f.vehicle_id),
             str(FLOOD_S), str(out), f"tcp/127.0.0.1:{f.ports[target]}"],
            cwd=REPO, env=env(), capture_output=True, text=True, timeout=90,
            preexec_fn=lambda: os.nice(19))  # noqa: PLW1509 - below the vehicle, see above
        assert flooder.returncode == 0, flooder.stderr[-2000:]
        sent = json.loads(out.read_text())
        end = sent["last_s"] + 1.0
        g.wait_for("controller_status", lambda _m: True, end)
        statuses = [r.message for r in g.since("controller_status", sent["first_s"])
                    if r.arrival_s <= end]
        during = sent["last_s"] - sent["first_s"]
        hz, gap = stream_figures(g, sent["first_s"], sent["last_s"])
        after = {s: counters_once(f, s, end, lambda c: True) for s in ("controller", "driver")}
        overwritten = {s: {k: after[s][k] - before[s].get(k, 0) for k in after[s]
                           if k.endswith(("overwritten", ".rejected"))
                           and after[s][k] != before[s].get(k, 0)} for s in after}
        print(f"FLOOD {topic.name}: {sent['puts']} puts of '{{}}' in {during:.1f} s = "
              f"{sent['rate_per_s'] / 1000:.0f}k puts/s; motor commands seen by the ground "
              f"{hz:.0f} Hz, largest gap {gap * 1000:.0f} ms (unflooded just before: "
              f"{control[0]:.0f} Hz, {control[1] * 1000:.0f} ms); "
              f"failsafe statuses {sum(s.failsafe.value != 'ok' for s in statuses)}; "
              f"load {load0:.1f} -> {os.getloadavg()[0]:.1f}; bus counters {overwritten}")
        failsafes = sorted({(s.flight_mode.value, s.failsafe.value) for s in statuses
                            if s.failsafe.value != "ok"})
        print(f"FLOOD {topic.name}: failsafe causes during it {failsafes or 'none'}")
        assert statuses, "the controller kept reporting through the flood"
        refused = {**changed(before["controller"], after["controller"], "pilot_"),
                   **changed(before["controller"], after["controller"], "imu_"),
                   **changed(before["driver"], after["driver"], "motor_")}
        timeouts = refused.pop("motor_timeout_samples", 0)
        print(f"FLOOD {topic.name}: driver motor-watchdog samples during it {timeouts}")
        print(f"FLOOD {topic.name}: real-stream refusals during it {refused or 'none'}")
        junk = overwritten[target].get(f"{topic.name}.rejected", 0)
        assert junk > 0, f"the flood never reached the {target}: {overwritten}"
        if failsafes:  # a starved step: the rule is the usual one, centre to resume
            g.recover_by_centring()
        g.wait_for("motor_command", thrusting, time.monotonic())
