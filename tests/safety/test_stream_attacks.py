"""The lockout attacks of the stream bounds, over real processes: `blimp driver` and `blimp
controller` flying with this process as the pilot, and a raw-zenoh attacker process of its own
(`tests/safety/stream_attacker.py`) forging messages inside the live sessions, unsigned.

Each must show: every forgery refused and counted by kind, none of its marks in any status or
applied thrust, no failsafe, and the real stream followed throughout (none of its messages
refused). The numbers for the README's attack table are printed:
`pytest -s tests/safety/test_stream_attacks.py | grep ATTACK`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import Any

import pytest

from tests.helpers.procs import REPO, env
from tests.safety.rig import Flight, flight, thrusting

pytestmark = [pytest.mark.zenoh]


def attack(f: Flight, name: str, tmp_path) -> dict[str, Any]:  # noqa: ANN001
    out = tmp_path / f"{name}.json"
    endpoints = [f"tcp/127.0.0.1:{f.ports[n]}" for n in ("controller", "driver")]
    done = subprocess.run(
        [sys.executable, "-m", "tests.safety.stream_attacker", f.vehicle_id, name, str(out),
         *endpoints], cwd=REPO, env=env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(out.read_text())


def counters_once(f: Flight, service: str, after_s: float, wanted) -> dict[str, int]:  # noqa: ANN001
    """The service's counters from its first heartbeat after `after_s` that satisfies `wanted`
    (heartbeats come once a second; the refusals are counted as they arrive)."""
    beat = f.ground.wait_for(
        "heartbeat", lambda m: m.service == service and wanted(m.counters), after_s, 20.0)
    return beat.message.counters


def changed(before: dict[str, int], after: dict[str, int], prefix: str) -> dict[str, int]:
    """The service's own verdict counters (`pilot_...`, not the bus's `pilot_command....`) that
    moved between two heartbeats."""
    return {k: after[k] - before.get(k, 0) for k in after
            if k.startswith(prefix) and "." not in k and after[k] != before.get(k, 0)
            and k not in ("imu_new_sessions",)}


def no_failsafe_between(f: Flight, start_s: float, end_s: float) -> list[Any]:
    f.ground.wait_for("controller_status", lambda _m: True, end_s)  # the window is recorded
    statuses = [r.message for r in f.ground.since("controller_status", start_s)
                if r.arrival_s <= end_s]
    assert statuses, "the controller reported during the attack"
    beats = [r.message for r in f.ground.since("heartbeat", 0.0)
             if r.message.service == "controller"]
    assert all(s.failsafe.value == "ok" for s in statuses), (sorted(
        {(s.flight_mode.value, s.arming.value, s.failsafe.value) for s in statuses}),
        beats[-1].counters)
    return statuses


@pytest.mark.timeout(120)
def test_a_higher_sequence_number_in_the_pilots_session_neither_flies_nor_locks_it_out(tmp_path):
    with flight(tmp_path, "hijack") as f:
        g = f.ground
        g.arm_and_fly()
        before = counters_once(f, "controller", time.monotonic(), lambda c: True)
        sent = attack(f, "pilot_hijack", tmp_path)
        statuses = no_failsafe_between(f, sent["first_s"], sent["last_s"] + 1.0)
        assert all(s.command_yaw_norm != -1.0 for s in statuses), "the forgery never flew"
        g.wait_for("motor_command", thrusting, time.monotonic())

        c = counters_once(f, "controller", sent["last_s"],
                          lambda c: c["pilot_seq_jump"] - before["pilot_seq_jump"] >= sent["sent"])
        refused = changed(before, c, "pilot_")
        print(f"ATTACK pilot hijack (seq +1000, {sent['sent']} sent): controller refused "
              f"{refused}; statuses in FAILSAFE during it and 1 s after: 0")
        assert refused == {"pilot_seq_jump": sent["sent"]}, "and no real command refused"


@pytest.mark.timeout(120)
def test_one_pilot_command_stamped_1e6_s_ahead_is_refused_and_the_pilot_followed(tmp_path):
    with flight(tmp_path, "future") as f:
        g = f.ground
        g.arm_and_fly()
        before = counters_once(f, "controller", time.monotonic(), lambda c: True)
        sent = attack(f, "pilot_future", tmp_path)
        statuses = no_failsafe_between(f, sent["first_s"], sent["last_s"] + 1.0)
        assert all(s.command_yaw_norm != -1.0 for s in statuses)
        g.wait_for("motor_command", thrusting, time.monotonic())
        c = counters_once(f, "controller", sent["last_s"],
                          lambda c: c["pilot_stamp_ahead"] > before["pilot_stamp_ahead"])
        print(f"ATTACK pilot stamped 1e6 s ahead (1 sent): pilot_stamp_ahead "
              f"{c['pilot_stamp_ahead'] - before['pilot_stamp_ahead']}, real commands refused "
              f"as stale {c['pilot_stale'] - before['pilot_stale']}")
        assert changed(before, c, "pilot_") == {"pilot_stamp_ahead": 1}, "no real one refused"


@pytest.mark.timeout(120)
def test_forged_motor_commands_in_the_controllers_session_never_move_a_motor(tmp_path):
    with flight(tmp_path, "motors") as f:
        g = f.ground
        g.arm_and_fly()
        before = counters_once(f, "driver", time.monotonic(), lambda c: True)
        sent = attack(f, "motor_forged", tmp_path)
        no_failsafe_between(f, sent["first_s"], sent["last_s"] + 1.0)
        g.wait_for("motor_command", thrusting, time.monotonic())
        truths = [r.message for r in g.since("sim_truth", sent["first_s"])]
        assert truths and all(t.thrust_n[4] == 0.0 and t.thrust_n[5] == 0.0 for t in truths)
        # the real controller's thrust stays applied
        g.wait_for("sim_truth", lambda t: sum(t.thrust_n[:4]) > 0.02, time.monotonic())

        def forged_counted(c: dict[str, int]) -> bool:
            return (c["motor_seq_jump"] + c["motor_stamp_ahead"] - before["motor_seq_jump"]
                    - before["motor_stamp_ahead"]) >= sent["sent"]
        c = counters_once(f, "driver", sent["last_s"], forged_counted)
        refused = changed(before, c, "motor_")
        print(f"ATTACK forged motors/command in the controller's session ({sent['sent']} sent): "
              f"driver refused {refused}; thrust on motors 4-5: 0 N")
        assert refused == {"motor_seq_jump": 10, "motor_stamp_ahead": 10}, \
            "and none of the real controller's commands"


@pytest.mark.timeout(120)
def test_imu_samples_stamped_0_29_s_ahead_cannot_hold_the_watchdog_off(tmp_path):
    with flight(tmp_path, "imuahead") as f:
        g = f.ground
        g.arm_and_fly()
        before = counters_once(f, "controller", time.monotonic(), lambda c: True)
        sent = attack(f, "imu_ahead", tmp_path)
        statuses = no_failsafe_between(f, sent["first_s"], sent["last_s"] + 0.5)
        assert all(s.omega_z_rad_s != -0.444 for s in statuses), "no forged sample stepped"
        c = counters_once(f, "controller", sent["last_s"],
                          lambda c: c["imu_stamp_ahead"] - before["imu_stamp_ahead"]
                          >= sent["sent"])
        window = [r for r in g.since("controller_status", sent["first_s"])
                  if r.arrival_s <= sent["last_s"]]
        span = sent["last_s"] - sent["first_s"]
        print(f"ATTACK IMU stamped 0.29 s ahead every 0.2 s ({sent['sent']} sent over "
              f"{span:.1f} s): imu_stamp_ahead {c['imu_stamp_ahead'] - before['imu_stamp_ahead']}"
              f", real samples refused {c['imu_stale'] - before['imu_stale']}, control steps "
              f"during the attack {len(window)} (statuses seen, one per step), status "
              f"{statuses[-1].flight_mode.value}/{statuses[-1].failsafe.value}")
        assert changed(before, c, "imu_") == {"imu_stamp_ahead": sent["sent"]}, \
            "and every real sample was stepped"
