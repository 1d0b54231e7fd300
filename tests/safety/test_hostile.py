"""Hostile input while flying, over real Zenoh processes: a separate attacker process sends
10,000 payloads to each input topic (pilot/command, imu, motors/command) of every hostile kind
while this process pilots the vehicle (tests/safety/attacker.py says what it sends).

Must show: no service crashes; no hostile value in any motor command, status or applied thrust;
every payload accounted for by kind in the services' own counters (their heartbeats); RSS
bounded. Timing is reported, not asserted (the bench measures step timing).
"""

from __future__ import annotations

import json
import sys
import time

import pytest

from schemas.common import FailsafeState, Mode
from tests.helpers.procs import REPO, env
from tests.helpers.vehicle_state import label
from tests.safety.rig import flight, thrusting

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
N = 10_000


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def settled(ground, service: str, after_s: float) -> dict[str, int]:  # noqa: ANN001
    """The service's counters once two consecutive heartbeats after `after_s` agree on every
    counter of refused input (nothing hostile in flight any more): a wait on its heartbeats."""
    words = ("rejected", "overwritten", "foreign", "not_allowed", "stale", "backwards",
             "implausible")

    def refused(counters: dict[str, int]) -> dict[str, int]:
        return {k: v for k, v in counters.items() if any(w in k for w in words)}

    def agreeing(m) -> bool:  # noqa: ANN001
        if m.service != service:
            return False
        beats = [r.message for r in ground.since("heartbeat", after_s)
                 if r.message.service == service]
        index = next(i for i, b in enumerate(beats) if b is m)
        return index > 0 and refused(beats[index - 1].counters) == refused(m.counters)

    return ground.wait_for("heartbeat", agreeing, after_s, 20.0).message.counters


def accounted(topic: str, sent: dict[str, int], overwritten: int,
              counted: dict[str, int]) -> None:
    """Every payload the services received is counted under its own kind, or dropped unread by a
    full mailbox (counted as overwritten, which may also take genuine messages): never counted
    under another kind. What is left, the services never received: the per-link ingress limit
    (zenoh's downsampling, `services.common.zenoh_config.ingress_downsampling`) drops the puts a
    peer sends closer together than 1/2000 s in zenoh's own threads, where no counter of the
    bus can see them; it is reported."""
    sent = dict(sent)
    if "spoofed+not_allowed" in counted:
        sent["spoofed+not_allowed"] = sent.pop("spoofed") + sent.pop("not_allowed")
    assert set(counted) == set(sent), topic
    missing = 0
    for kind, n in sent.items():
        assert 0 < counted[kind] <= n, (topic, kind, n, counted[kind], overwritten)
        missing += n - counted[kind]
    print(f"HOSTILE {topic}: {sum(sent.values())} sent, {missing} not counted by kind, "
          f"{overwritten} overwritten in the mailbox, {max(missing - overwritten, 0)} never "
          f"received (the per-link ingress limit)")


@pytest.mark.timeout(240)
def test_ten_thousand_hostile_payloads_per_topic_while_flying(tmp_path):
    import subprocess

    with flight(tmp_path, "hostile") as f:
        g = f.ground
        g.arm_and_fly(surge=0.6)
        g.wait_count("motor_command", 100, time.monotonic(), thrusting)  # 1 s of steady flight
        ctl, drv = f.children["controller"].proc, f.children["driver"].proc
        rss0 = {"controller": rss_mb(ctl.pid), "driver": rss_mb(drv.pid)}
        out = tmp_path / "sent.json"
        endpoints = [f"tcp/127.0.0.1:{f.ports[n]}" for n in ("controller", "driver")]
        t0 = time.monotonic()
        attacker = subprocess.run(
            [sys.executable, "-m", "tests.safety.attacker", "hostile", str(N), str(out),
             *endpoints], cwd=REPO, env=env(), capture_output=True, text=True, timeout=150)
        attack_s = time.monotonic() - t0
        assert attacker.returncode == 0, attacker.stderr[-2000:]
        sent = json.loads(out.read_text())
        rss1 = {"controller": rss_mb(ctl.pid), "driver": rss_mb(drv.pid)}

        assert ctl.poll() is None and drv.poll() is None, "no service crashed"
        recent = time.monotonic()
        # A flood that outlasts the pilot's or the IMU's timeout on a starved machine is a
        # failsafe, and one longer than `safety.failsafe_disarm_s` a disarm (both safe; the
        # statuses below must show that cause before any disarm). The pilot then arms again,
        # as a real one would; either way the flight goes on. (The services drain the flood
        # first: on a loaded 2-core machine that took longer than the rig's 15 s once.)
        g.wait_for("controller_status", lambda _m: True, recent, 45.0)
        if not g.since("controller_status", recent)[-1].message.armed:
            g.arm_and_fly(surge=0.6)
        g.wait_for("motor_command", thrusting, recent, 45.0)

        # Counters: every payload accounted for, by kind.
        c = settled(g, "controller", recent)
        d = settled(g, "driver", recent)
        print(f"HOSTILE sent {json.dumps(sent)}; attack took {attack_s:.1f} s")
        print(f"HOSTILE controller counters {json.dumps(c)}")
        print(f"HOSTILE driver counters {json.dumps(d)}")
        print(f"HOSTILE RSS before {rss0} after {rss1} (MB)")
        pilot_bus = {k: c.get(f"pilot_command.rejected.{k}", 0)
                     for k in ("malformed", "oversized", "duplicate_key", "key", "version")}
        imu_bus = {k: c.get(f"imu.rejected.{k}", 0)
                   for k in ("malformed", "oversized", "duplicate_key", "key")}
        motor_bus = {k: d.get(f"motor_command.rejected.{k}", 0)
                     for k in ("malformed", "oversized", "duplicate_key", "key")}
        accounted("pilot", sent["pilot"], c.get("pilot_command.overwritten", 0)
              + c.get("pilot_command.followed_overwritten", 0), {
            **pilot_bus, "coerced": c.get("pilot_command.rejected.invalid", 0),
            "not_allowed": c["pilot_not_allowed"], "foreign": c["pilot_foreign"],
            "stale": c["pilot_stale"], "replayed": c["pilot_seq_backwards"]})
        accounted("imu", sent["imu"], c.get("imu.overwritten", 0)
              + c.get("imu.followed_overwritten", 0), {
            **imu_bus, "coerced": c.get("imu.rejected.invalid", 0),
            "implausible": c["imu_implausible"], "stale": c["imu_stale"],
            "spoofed+not_allowed": c["imu_foreign"]})
        accounted("motor", sent["motor"], d.get("motor_command.overwritten", 0)
              + d.get("motor_command.followed_overwritten", 0), {
            **motor_bus, "coerced": d.get("motor_command.rejected.invalid", 0),
            "not_allowed": d["motor_not_allowed"], "foreign": d["motor_foreign"],
            "replayed": d["motor_seq_backwards"]})

        # No hostile value anywhere downstream.
        statuses = [r.message for r in g.since("controller_status", t0)]
        motors = [r.message for r in g.since("motor_command", t0)
                  if r.message.header.source == "controller"
                  and r.message.header.session == statuses[-1].header.session]
        truths = [r.message for r in g.since("sim_truth", t0)]
        assert statuses and motors and truths
        states = sorted({(s.flight_mode.value, s.arming.value, s.failsafe.value)
                         for s in statuses})
        # A failsafe is a safe reaction (a stall of a loaded machine); a hostile arm, disarm or
        # mode request obeyed would show as another mode, or as a disarm with no failsafe before
        # it (the failsafe's disarm comes after `safety.failsafe_disarm_s` in failsafe).
        print(f"HOSTILE controller states during the attack: {states}")
        flown = statuses[0].flight_mode
        assert flown is not Mode.MANUAL and statuses[0].armed
        for before, after in zip(statuses, statuses[1:], strict=False):
            if before.armed and not after.armed:
                assert before.failsafe is not FailsafeState.OK, (label(before), label(after))
            if after.flight_mode is not before.flight_mode:
                # Only while disarmed, which the loop above allows after a failsafe's disarm
                # alone: then nobody holds the vehicle and, unsigned, any pilot session may
                # select its mode (the "foreign" payloads ask for MANUAL; a mode command never
                # arms, and their deflected sticks could not); armed, no mode ever changes.
                assert not before.armed and not after.armed, (label(before), label(after))
        assert all(s.command_yaw_norm == 0.0 for s in statuses), "no hostile yaw command"
        assert all(s.omega_z_rad_s != -0.444 and s.omega_y_rad_s != 0.777 for s in statuses)
        assert all(m.throttle_norm[4] == 0.0 and m.throttle_norm[5] == 0.0 for m in motors)
        assert all(t.thrust_n[4] == 0.0 and t.thrust_n[5] == 0.0 for t in truths), \
            "no hostile motor command applied"
        # Memory: mailboxes are bounded and oversized payloads are refused before they are
        # copied. What remains is zenoh's own: a burst of 4 MB payloads grows a bare zenoh-python
        # subscriber too (lab/measure/big_payload_rss.py), ~20 MB here for the 5 per topic.
        for name in rss0:
            assert rss1[name] - rss0[name] < 40.0, (name, rss0, rss1)
