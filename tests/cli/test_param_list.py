"""`blimp param list` with no controller to ask, and timeouts out of order refused at start: each
run as a user runs it (a process; the errors one line, exit code 2)."""

from __future__ import annotations

import subprocess

import pytest

from services.controller.params import PARAM_INFO
from tests.helpers.procs import BLIMP, REPO, env, run_blimp


def _rows(stdout: str) -> dict[str, list[str]]:
    lines = stdout.splitlines()
    header = lines[2]
    starts = [header.index(word) for word in header.split()]
    cells = [[line[a:b].strip() for a, b in zip(starts, [*starts[1:], None], strict=True)]
             for line in lines[3:]]
    return {c[0]: c[1:] for c in cells}


@pytest.mark.timeout(60)
def test_offline_lists_every_default_with_its_declarations():
    result = run_blimp("param", "list", "--offline")
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[0] == "# defaults (--offline: no controller asked)"
    rows = _rows(result.stdout)
    assert list(rows) == list(PARAM_INFO)
    assert rows["safety.failsafe_disarm_s"][:4] == ["5", "s", "(0, 600]", "no"]
    assert rows["turn.protect_window"][:4] == ["true", "-", "true|false", "yes"]
    assert rows["balancing.kd_n_s_per_rad"][4].startswith("Kd: force per rad/s of pitch rate")


@pytest.mark.timeout(60)
def test_with_no_session_it_says_it_lists_the_defaults(tmp_path):
    result = subprocess.run([*BLIMP, "param", "list", "--vehicle-id", "nobody"],
                            capture_output=True, text=True, timeout=50, cwd=REPO,
                            env={**env(), "BLIMP_RUNTIME_DIR": str(tmp_path)},
                            stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("# defaults: no running session of vehicle 'nobody'")
    assert _rows(result.stdout)["safety.pilot_timeout_s"][0] == "0.5"


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "args,fragment",
    [
        (["driver", "--set", "motor_timeout_s=0.5"],
         "the driver's motor_timeout_s (0.5 s) must be at most the controller's imu_timeout_s"),
        (["controller", "--set", "imu_timeout_s=0.2"],
         "the driver's motor_timeout_s (0.25 s) must be at most the controller's imu_timeout_s "
         "(0.2 s)"),
        (["controller", "--set", "params.safety.pilot_timeout_s=0.3"],
         "must be below safety.pilot_timeout_s (0.3 s)"),
        # each alone is in order with the other's documented values; together they are not
        (["sim", "--driver-set", "imu_rate_hz=10",
          "--controller-set", "params.safety.max_step_dt_s=0.05"],
         "the driver's IMU period (1 / imu_rate_hz) (0.1 s) must be below safety.max_step_dt_s"),
    ],
)
def test_timeouts_out_of_order_are_refused_at_start_in_one_line(args, fragment):
    result = run_blimp(*args, timeout_s=50)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0], lines
