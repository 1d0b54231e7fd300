"""Deployment files: compose validated offline, every service command parses, configs load."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
import zenoh

from services.common.vehicle import VehicleParams, load_vehicle_params
from tests.helpers.procs import REPO, run_blimp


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
    result = run_blimp(*command, "--help", timeout_s=30)
    assert result.returncode == 0, f"{name}: {result.stderr}"


@pytest.mark.parametrize(
    "path", sorted((REPO / "deploy" / "zenoh").glob("*.json5")), ids=lambda p: p.name
)
def test_zenoh_configs_load(path: Path):
    zenoh.Config.from_file(str(path))


def test_dockerfile_installs_from_the_wheelhouse_as_non_root():
    dockerfile = (REPO / "deploy" / "Dockerfile").read_text()
    assert "ARG BASE_IMAGE=docker.io/library/python:3.11-slim" in dockerfile
    assert "FROM ${BASE_IMAGE}" in dockerfile
    installs = [line for line in dockerfile.splitlines() if "pip install" in line]
    assert installs and all("--no-index" in line for line in installs)  # no network in the build
    assert "USER blimp" in dockerfile and "COPY deploy " in dockerfile
    ignore = (REPO / ".dockerignore").read_text().split()
    assert ignore[ignore.index("*"):] == ["*", "!build/wheelhouse", "!deploy", "deploy/certs"]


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
