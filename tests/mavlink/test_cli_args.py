"""`blimp mavlink` refuses bad arguments with one `error:` line and exit code 2.

The argument checks run in process (typer's runner: they end before any session opens); one
case runs as a user runs it, through `python -m services.cli`, with an endpoint that fails.
"""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from services.cli import app
from tests.helpers.procs import run_blimp

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize(("args", "says"), [
    (("--vehicle", "Blimp!"), "--vehicle 'Blimp!'"),
    (("--vehicle", "a=1", "--vehicle", "b=1"), "distinct"),
    (("--vehicle", "a=1", "--vehicle", "b"), "for every vehicle or for none"),
    (("--vehicle", "a=255"), "1-254"),
    (("--mavlink", "serial:/dev/ttyUSB0"), "--mavlink"),
    (("--mavlink", "udpout:127.0.0.1:99999"), "--mavlink"),
    (("--identity", "px4"), "--identity"),
    (("--attitude-source", "gps"), "--attitude-source"),
    (("--set", "link.rate_hz=5"), "rate_hz"),
    (("--mode", "peer"), "--zenoh-mode"),
    (("--signing-key", "/nonexistent/blimp.key"), "--signing-key: signing key file"),
    (("--set", "link.rcmap_yaw=9"), "rcmap_yaw"),
    (("--set", "link.gcs_timeout_s=0.1"), "gcs_timeout_s"),
])
def test_bad_arguments_are_one_line_and_exit_2(args, says):
    result = CliRunner().invoke(app, ["mavlink", *args])
    assert result.exit_code == 2, (result.output, result.exception)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and says in errors[0], result.stderr


def test_an_endpoint_that_cannot_open_is_one_line_as_a_user_runs_it():
    result = run_blimp("mavlink", "--mavlink", "udpin:1.2.3.4:80", "--connect",
                       "tcp/127.0.0.1:1", timeout_s=40)
    assert result.returncode == 2, result.stderr
    says = "--mavlink udpin:1.2.3.4:80: Cannot assign"
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and says in errors[0], result.stderr
    assert "Traceback" not in result.stderr


def test_an_empty_signing_key_file_is_one_line(tmp_path):
    key = tmp_path / "empty.key"
    key.write_text("\n")
    result = CliRunner().invoke(app, ["mavlink", "--signing-key", str(key)])
    assert result.exit_code == 2, (result.output, result.exception)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "empty" in errors[0], result.stderr
