"""Deployment files: compose validated offline, every service command parses, configs load."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml

from services.common.vehicle import VehicleParams, load_vehicle_params
from services.common.zenoh_config import ZenohSettings, build_config
from tests.helpers.procs import REPO, run_blimp, tracked_copy


@pytest.mark.timeout(60)
def test_compose_file_is_valid():
    compose = shutil.which("docker-compose")
    if compose is None:
        pytest.fail(
            "docker-compose is missing: `make test` installs it (deploy/setup/system-deps.sh)"
        )
    result = subprocess.run(
        [compose, "config", "-q"], cwd=REPO, capture_output=True, text=True, timeout=30
    )
    assert result.returncode == 0, result.stderr


def _compose_commands() -> list[tuple[str, list[str]]]:
    data = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    return [(name, svc["command"]) for name, svc in data["services"].items()]


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "name,command", _compose_commands(), ids=lambda x: x if isinstance(x, str) else ""
)
def test_compose_commands_parse(name, command):
    # `--help` is eager: it does not check values, but an unknown option fails before it; and
    # every option the compose file gives must be one the command lists.
    result = run_blimp(*command, "--help", timeout_s=30)
    assert result.returncode == 0, f"{name}: {result.stderr}"
    for option in (word for word in command if word.startswith("--")):
        assert option in result.stdout, f"{name}: {option} is not an option of {command[0]}"


def test_compose_flies_the_default_flight_mode_as_blimp_sim_does():
    """No --flight-mode for the controller, and the pilot's maneuver asks for no other mode."""
    from services.controller.law_table import DEFAULT_FLIGHT_MODE
    from services.pilot.script import load_maneuver

    commands = dict(_compose_commands())
    assert "--flight-mode" not in commands["controller"]
    pilot = commands["pilot"]
    script = pilot[pilot.index("--input") + 1].removeprefix("script:")
    requested = {k.sticks.mode_request for k in load_maneuver(REPO / script).keyframes} - {None}
    assert requested <= {DEFAULT_FLIGHT_MODE}, requested


@pytest.mark.parametrize("name", ["docker-compose.yml", "deploy/Dockerfile", ".dockerignore"])
def test_the_files_the_container_recipes_name_exist(name):
    import re

    text = (REPO / name).read_text()
    named = {m.rstrip(".,:;)`'\"") for m in re.findall(r"\bdeploy/[\w./-]+", text)}
    assert named, name
    missing = sorted(p for p in named if not (REPO / p).exists())
    assert not missing, f"{name} names {missing}, which do not exist"


@pytest.mark.parametrize(
    "path", sorted((REPO / "deploy" / "zenoh").glob("*.json5")), ids=lambda p: p.name
)
def test_zenoh_configs_have_the_role_their_name_says(path: Path):
    """Each shipped config loads through the services' own loader (`--zenoh-config FILE`) in the
    session mode its name says, with multicast scouting off (nothing joins a session by
    surprise); a router has somewhere to listen, a client a router to connect to."""
    config = build_config(ZenohSettings(config_file=path))
    mode = json.loads(config.get_json("mode"))
    assert mode == ("router" if "router" in path.name else "client")
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    if mode == "router":
        assert json.loads(config.get_json("listen/endpoints"))
    else:
        assert json.loads(config.get_json("connect/endpoints"))


@pytest.mark.timeout(240)
def test_a_wheel_install_finds_the_maneuvers_it_flies_by_name(tmp_path: Path):
    """`pip install .` (not -e) leaves no checkout behind: the maneuver files `script:default`
    and `script:square` must travel in the wheel. The wheel is built by pip with the venv's own
    setuptools (the dev extra's; no network) and run from its unpacked files, outside the
    repository."""
    # From a copy of the files git would clone: an in-tree build would leave build/lib behind
    # in the checkout, and a stale build/lib would hide what the wheel really carries.
    source = tracked_copy(tmp_path / "source")
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(tmp_path), str(source)],
        capture_output=True, text=True, timeout=200, stdin=subprocess.DEVNULL,
    )
    assert build.returncode == 0, build.stderr
    (wheel,) = tmp_path.glob("blimp_assist-*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as archive:
        archive.extractall(site)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run(
        [sys.executable, "-c", "import services, services.pilot.script as s; "
         "print(services.__file__); print(s.SHIPPED_MANEUVERS_DIR)"],
        cwd=elsewhere, env=env, capture_output=True, text=True, timeout=60,
    )
    package_file, maneuvers = where.stdout.split()
    assert Path(package_file).is_relative_to(site), where.stdout  # the wheel's copy runs
    assert Path(maneuvers).is_relative_to(site)
    for name in ("default", "square"):
        # The pilot is checked before the vehicle file: reaching the vehicle file's error means
        # the maneuver was found and parsed.
        result = subprocess.run(
            [sys.executable, "-m", "services.cli", "sim", "--pilot", f"script:{name}",
             "--vehicle-file", "/nonexistent/vehicle.toml"],
            cwd=elsewhere, env=env, capture_output=True, text=True, timeout=60,
            stdin=subprocess.DEVNULL,
        )
        assert result.returncode == 2 and "/nonexistent/vehicle.toml" in result.stderr, (
            result.stderr)


def test_dockerfile_builds_from_the_context_offline_only_on_request_and_runs_as_non_root():
    dockerfile = (REPO / "deploy" / "Dockerfile").read_text()
    assert "ARG BASE_IMAGE=docker.io/library/python:3.11-slim" in dockerfile
    assert "FROM ${BASE_IMAGE}" in dockerfile
    # The project's own sources come from the build context; the wheelhouse is optional (a
    # pattern COPY: a fresh clone has none) and used only with WHEELHOUSE=1.
    for source in ("schemas", "services", "dashboards", "deploy"):
        assert f"COPY {source} " in dockerfile, source
    assert "COPY pyproject.toml build/wheelhouse/dep[s] " in dockerfile
    assert "USER blimp" in dockerfile
    ignore = (REPO / ".dockerignore").read_text().split()
    kept = {line[1:] for line in ignore if line.startswith("!")}
    assert {"pyproject.toml", "schemas", "services", "dashboards", "deploy"} <= kept
    assert "lab" not in kept  # the lab is a distribution of its own, not in the product image
    assert "deploy/certs" in ignore  # never keys or certificates in an image
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    args = compose["x-blimp"]["build"]["args"]
    assert args["WHEELHOUSE"] == "${BLIMP_WHEELHOUSE:-0}"


def test_every_compose_service_has_a_heartbeat_health_check_and_a_restart_policy():
    data = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    for name, svc in data["services"].items():
        test = svc["healthcheck"]["test"]
        assert test[:3] == ["CMD", "python3", "deploy/container/healthcheck.py"], name
        assert test[3] == name, name
        assert svc["restart"] in ("on-failure", "unless-stopped"), name
        assert svc["stop_signal"] == "SIGTERM", name
    # down stops in reverse dependency order: the pilot first, the driver after the controller
    assert "controller" in data["services"]["pilot"]["depends_on"]
    assert "driver" in data["services"]["controller"]["depends_on"]


def test_default_vehicle_file_matches_defaults():
    assert load_vehicle_params(REPO / "deploy" / "vehicles" / "gt-mab.toml") == VehicleParams()
