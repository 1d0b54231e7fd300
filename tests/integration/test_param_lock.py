"""Parameters over real processes: `blimp param list|set` (each a process of its own) against a
real controller and driver, flown by this test's own Zenoh session as the pilot.

While the vehicle is armed (FAILSAFE included) a `safety.*` set is refused with the reason and
changes nothing; a gain set is taken; once disarmed the same safety set is accepted. A phase set
alone gets the other phase from the controller's one window rule.
"""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from schemas.params import ParamReply
from schemas.topics import CONTROLLER_PARAMS
from tests.helpers.procs import BLIMP, REPO, env
from tests.safety.rig import Flight, flight

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]
VEHICLE = "plock"
REFUSED = "error: refused: safety.pilot_timeout_s cannot change while armed: disarm first"


def blimp_param(f: Flight, *args: str) -> subprocess.CompletedProcess[str]:
    """`blimp param ARGS` as its own process, connected to the flight's controller."""
    return subprocess.run(
        [*BLIMP, "param", *args, "--vehicle-id", VEHICLE,
         "--connect", f"tcp/127.0.0.1:{f.ports['controller']}"],
        capture_output=True, text=True, timeout=60, cwd=REPO, env=env(), stdin=subprocess.DEVNULL)


def query(f: Flight, body: dict) -> ParamReply:
    """The same queryable, asked from this test's own session (fast: no process start)."""
    replies = f.ground.bus.query(CONTROLLER_PARAMS.key(VEHICLE), json.dumps(body).encode(), 5.0)
    assert replies, "no controller answered"
    return ParamReply.model_validate_json(replies[0])


def listed(f: Flight) -> dict[str, list[str]]:
    out = blimp_param(f, "list")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == f"# values of the running controller of vehicle {VEHICLE!r}", lines[:2]
    header = lines[2]
    assert header.split() == ["name", "value", "unit", "bounds", "armed", "meaning"]
    starts = [header.index(word) for word in header.split()]
    cells = [[line[a:b].strip() for a, b in zip(starts, [*starts[1:], None], strict=True)]
             for line in lines[3:]]
    return {c[0]: c[1:] for c in cells}


@pytest.mark.timeout(240)
def test_safety_is_locked_while_armed_and_the_window_rule_holds_over_processes(tmp_path):
    with flight(tmp_path, VEHICLE) as f:
        f.ground.wait_for("controller_status", lambda s: not s.armed, 0.0, 60.0)

        rows = listed(f)
        assert rows["safety.pilot_timeout_s"][:4] == ["0.5", "s", "(0, 5]", "no"]
        assert rows["balancing.kp_n_per_rad"][:4] == ["0.6", "N/rad", "[0, 10]", "yes"]
        assert rows["window.hand_back"][:4] == ["literal", "-", "repeat|literal", "yes"]

        # disarmed: a safety set is taken (a short disarm time, for the end of this test)
        ok = blimp_param(f, "set", "safety.failsafe_disarm_s=3")
        assert ok.returncode == 0, ok.stderr
        assert json.loads(ok.stdout)["safety.failsafe_disarm_s"] == 3
        # one phase alone: the controller gives the other phase the rest of the window
        phase = blimp_param(f, "set", "balancing_s=0.12")
        assert phase.returncode == 0, phase.stderr
        window = json.loads(phase.stdout)
        assert (window["window.window_s"], window["window.balancing_s"],
                window["window.stabilising_s"]) == (0.2, 0.12, 0.08)

        # the same rule when the queryable is asked directly (any client, not only the CLI)
        direct = query(f, {"op": "set", "source": "ground",
                           "values": {"window.stabilising_s": 0.05}})
        assert direct.ok, direct.error
        assert (direct.values["window.balancing_s"], direct.values["window.stabilising_s"]) == \
            (0.15, 0.05)

        # a named preset: its values set as one, and the status says which preset holds
        preset = blimp_param(f, "preset", "held-repeat")
        assert preset.returncode == 0, preset.stderr
        assert json.loads(preset.stdout)["window.hand_back"] == "repeat"
        f.ground.wait_for("controller_status", lambda s: s.param_preset == "held-repeat",
                          0.0, 10.0)
        unknown = blimp_param(f, "preset", "fast")
        assert unknown.returncode == 2 and "held-repeat" in unknown.stderr, unknown.stderr

        f.ground.arm_and_fly()
        refused = blimp_param(f, "set", "safety.pilot_timeout_s=0.6")
        assert refused.returncode == 2 and refused.stderr.strip() == REFUSED, refused.stderr
        gain = blimp_param(f, "set", "balancing.kp_n_per_rad=0.61")  # a gain may change armed
        assert gain.returncode == 0, gain.stderr
        assert json.loads(gain.stdout)["safety.pilot_timeout_s"] == 0.5  # the refusal kept it

        # FAILSAFE (the pilot falls silent) still counts as armed ...
        f.ground.publishing = False
        lost = f.ground.wait_for("controller_status",
                                 lambda s: s.armed and s.failsafe.value != "ok",
                                 time.monotonic(), 10.0)
        in_failsafe = query(f, {"op": "set", "source": "ground",
                                "values": {"safety.pilot_timeout_s": 0.6}})
        assert not in_failsafe.ok and "cannot change while armed" in (in_failsafe.error or "")
        # ... until it disarms (failsafe_disarm_s later): then the same set is accepted
        f.ground.wait_for("controller_status", lambda s: not s.armed,
                          lost.arrival_s, 20.0)
        accepted = blimp_param(f, "set", "safety.pilot_timeout_s=0.6")
        assert accepted.returncode == 0, accepted.stderr
        assert listed(f)["safety.pilot_timeout_s"][0] == "0.6"
        # and one out of the timeouts' order is refused with the rule
        order = blimp_param(f, "set", "safety.max_step_dt_s=0.28")
        assert order.returncode == 2, order.stdout
        assert order.stderr.startswith("error: refused: safety.max_step_dt_s (0.28 s) must be "
                                       "at most the driver's motor_timeout_s (0.25 s)"), \
            order.stderr
