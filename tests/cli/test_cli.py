"""The CLI, run as a user runs it: bad input gets one line and exit code 2, never a traceback."""

from __future__ import annotations

import json
import time

import pytest

from tests.helpers.procs import BLIMP, free_port, run_blimp, spawn


def _one_line_error(result) -> str:
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "args,fragment",
    [
        (["sim", "--flight-mode", "turbo"], "--flight-mode"),
        (["sim", "--mode", "manual"], "--flight-mode"),
        (["driver", "--mode", "client"], "--zenoh-mode"),
        (["telemetry", "--mode", "peer"], "--zenoh-mode"),
        (["sim", "--driver-set", "imu_rate_hz=0"], "imu_rate_hz"),
        (["sim", "--pilot-set", "rate_hz=1"], "rate_hz"),
        (["sim", "--controller-set", "params.no_such_gain=1"], "no_such_gain"),
        (["sim", "--pilot", "bogus"], "--pilot"),
        (["sim", "--pilot", "synthetic:99"], "participant"),
        (["sim", "--pilot", "synthetic:1", "--pilot-set", "synthetic_seed=7"],
         "synthetic.seed"),
        (["pilot", "--input", "synthetic:1", "--set", "synthetic_give_up_s=9"],
         "synthetic.give_up_s"),
        (["sim", "--vehicle-file", "/nonexistent.toml"], "nonexistent"),
        (["pilot", "--input", "bogus"], "--input"),
        (["telemetry", "--vehicle", "A/*"], "--vehicle"),
        (["telemetry", "--vehicle", "a/b"], "--vehicle"),
        (["param", "get", "--vehicle-id", "x/*"], "--vehicle-id"),
        (["sim", "--duration", "-1"], "--duration"),
        (["sim", "--vehicle-id", "Bad Id"], "vehicle id"),
        (["sim", "--pilot", "script:/nonexistent/maneuver.txt"], "nonexistent"),
        (["sim", "--pilot", "script:/nonexistent"], "/nonexistent:"),  # as given, no .txt added
        (["driver", "--connect", "127.0.0.1:7447"], "tcp/HOST:PORT"),
        (["driver", "--zenoh-mode", "satellite"], "zenoh mode"),
        (["driver", "--imu-rate", "-5"], "imu_rate_hz"),
        (["driver", "--backend", "hardware"], "hardware"),
        (["driver", "--vehicle-file", "/nonexistent.toml"], "nonexistent"),
        (["controller", "--flight-mode", "turbo"], "--flight-mode"),
        (["controller", "--set", "params.window_s=banana"], "window_s"),
        (["controller", "--set", "params.no_such_gain=1"], "no_such_gain"),
        (["driver", "--zenoh-config", "/nonexistent.json5"], "does not exist"),
    ],
)
def test_bad_arguments_give_one_line(args, fragment):
    line = _one_line_error(run_blimp(*args, timeout_s=30))
    assert line.startswith("error:") and fragment in line, line


@pytest.mark.timeout(60)
def test_bad_config_files_give_one_line(tmp_path):
    bad_toml = tmp_path / "driver.toml"
    bad_toml.write_text("imu_rate_hz = [oops\n")
    assert "not valid TOML" in _one_line_error(run_blimp("driver", "--config", str(bad_toml)))
    bad_value = tmp_path / "driver2.toml"
    bad_value.write_text("imu_rate_hz = 'fast'\n")
    assert "imu_rate_hz" in _one_line_error(run_blimp("driver", "--config", str(bad_value)))
    vehicle = tmp_path / "vehicle.toml"
    vehicle.write_text("mass_kg = -1\n")
    assert "mass_kg" in _one_line_error(run_blimp("driver", "--vehicle-file", str(vehicle)))
    maneuver = tmp_path / "m.txt"
    maneuver.write_text("0.0 0 0 0 0\n1.0 2.0 0 0 0\n2.0 end\n")
    line = _one_line_error(run_blimp("sim", "--pilot", f"script:{maneuver}"))
    assert ":2" in line or "line 2" in line, line


@pytest.mark.timeout(30)
def test_topics_lists_the_topic_table():
    result = run_blimp("topics")
    assert result.returncode == 0 and "blimp/<vehicle_id>/imu" in result.stdout


@pytest.mark.zenoh
@pytest.mark.timeout(90)
def test_param_get_and_set_over_zenoh():
    port = free_port()
    with spawn(
        *BLIMP, "controller", "--vehicle-id", "ptest", "--listen", f"tcp/127.0.0.1:{port}"
    ):
        connect = ["--connect", f"tcp/127.0.0.1:{port}", "--vehicle-id", "ptest"]
        deadline = time.monotonic() + 30
        while True:
            got = run_blimp("param", "get", *connect, timeout_s=30)
            if got.returncode == 0 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert got.returncode == 0, got.stderr
        values = json.loads(got.stdout)
        assert values["window.balancing_s"] == pytest.approx(0.1)
        ok = run_blimp(
            "param", "set", "window.balancing_s=0.12", "window.stabilising_s=0.08", *connect,
            timeout_s=30,
        )
        assert ok.returncode == 0, ok.stderr
        assert json.loads(ok.stdout)["window.balancing_s"] == pytest.approx(0.12)
        refused = run_blimp("param", "set", "window.balancing_s=-1", *connect, timeout_s=30)
        line = _one_line_error(refused)
        assert "refused" in line and "balancing_s" in line
        unknown = run_blimp("param", "set", "no_such_gain=1", *connect, timeout_s=30)
        assert "no_such_gain" in _one_line_error(unknown)
        after = json.loads(run_blimp("param", "get", *connect, timeout_s=30).stdout)
        assert after["window.balancing_s"] == pytest.approx(0.12)  # refused sets changed nothing
