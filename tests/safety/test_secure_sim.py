"""`blimp sim --secure`: a whole session through a mutual-TLS router with per-role access
control, made from the shipped certificate script and configs."""

from __future__ import annotations

import re

import pytest

from tests.helpers.procs import run_blimp

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]


@pytest.mark.timeout(120)
def test_a_secured_session_arms_and_flies_the_script(tmp_path):
    result = run_blimp("sim", "--secure", "--duration", "14", "--no-telemetry",
                       "--vehicle-id", "secsim", timeout_s=100, cwd=tmp_path)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out[-2000:]
    assert "[router    ]" in out and re.search(r"armed, flight mode [a-z_]+", out), out[-2000:]
    north = [float(m) for m in re.findall(r"pos N ([+-][0-9.]+)", out)]
    assert north and max(north) > 0.3, out[-2000:]  # the script's surge moved it forward
    assert (tmp_path / "runs" / "secure" / "certs" / "ca.crt").is_file()
    key = tmp_path / "runs" / "secure" / "certs" / "vehicle.key"
    assert key.stat().st_mode & 0o077 == 0, "private keys readable by their owner only"
