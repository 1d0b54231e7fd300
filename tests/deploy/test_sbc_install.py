"""The SBC install (deploy/sbc/install.sh staged with --root) and the units, checked by systemd.

`systemd-analyze verify --root` needs the host's own units (sysinit.target, network-online.target
...) under the root: they are copied from /lib/systemd/system. The vehicle install is real (a venv
with blimp-assist[vehicle] from pip's cache/index); the ground units are verified against a
placeholder executable, since installing the ground extra (~1 GB) here would only slow the suite.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.helpers.procs import REPO

UNITS = REPO / "deploy" / "systemd"
VEHICLE_UNITS = ("blimp-router-onboard.service", "blimp-driver.service",
                 "blimp-controller.service", "blimp-vehicle.target")
GROUND_UNITS = ("blimp-router-ground.service", "blimp-telemetry.service", "blimp-pilot.service",
                "blimp-ground.target")


def _analyzer() -> str:
    path = shutil.which("systemd-analyze")
    if path is None or not Path("/lib/systemd/system/sysinit.target").exists():
        pytest.skip("systemd-analyze (Debian's systemd) is not installed here")
    return path


def _verify(root: Path, units: tuple[str, ...]) -> subprocess.CompletedProcess[str]:
    lib = root / "lib" / "systemd" / "system"
    if not lib.exists():
        shutil.copytree("/lib/systemd/system", lib, symlinks=True)
    return subprocess.run(
        [_analyzer(), "verify", f"--root={root}", "--man=no",
         *(str(root / "etc" / "systemd" / "system" / u) for u in units)],
        capture_output=True, text=True, timeout=60)


def test_every_unit_is_installed_by_one_role():
    assert {p.name for p in UNITS.iterdir()} == set(VEHICLE_UNITS) | set(GROUND_UNITS)


@pytest.mark.parametrize("unit", [u for u in (*VEHICLE_UNITS, *GROUND_UNITS)
                                  if u.endswith(".service")])
def test_units_restart_are_ordered_and_have_a_watchdog(unit):
    text = (UNITS / unit).read_text()
    for line in ("Type=notify", "NotifyAccess=main", "Restart=always",
                 "RestartPreventExitStatus=2", "KillSignal=SIGTERM", "User=blimp"):
        assert line in text, f"{unit}: {line}"
    assert "WatchdogSec=" in text and "After=" in text and "WantedBy=blimp-" in text


def test_driver_and_controller_start_after_the_onboard_router():
    driver = (UNITS / "blimp-driver.service").read_text()
    controller = (UNITS / "blimp-controller.service").read_text()
    assert "After=blimp-router-onboard.service" in driver
    assert "After=blimp-router-onboard.service blimp-driver.service" in controller
    for text in (driver, controller):
        assert "/etc/blimp/vehicle-onboard.json5" in text  # onboard: loopback, not the radio


@pytest.mark.timeout(60)
def test_ground_units_verify_clean(tmp_path):
    _analyzer()
    system = tmp_path / "etc" / "systemd" / "system"
    system.mkdir(parents=True)
    for unit in GROUND_UNITS:
        shutil.copy(UNITS / unit, system / unit)
    blimp = tmp_path / "opt" / "blimp" / "venv" / "bin" / "blimp"
    blimp.parent.mkdir(parents=True)
    blimp.write_text("#!/bin/sh\nexit 0\n")  # the analyzer checks that ExecStart exists
    blimp.chmod(0o755)
    result = _verify(tmp_path, GROUND_UNITS)
    assert result.returncode == 0 and result.stderr.strip() == "", result.stderr


def vehicle_credentials(folder: Path) -> Path:
    """What the ground install hands the vehicle (its /etc/blimp/vehicle-credentials): the CA's
    certificate, the vehicle's certificate and key, the ground, controller and driver keys."""
    from services.common.keys import init_keys
    from services.secure import make_certs

    make_certs(folder / "all-certs")
    init_keys(folder / "all-keys")
    bundle = folder / "vehicle-credentials"
    (bundle / "keys").mkdir(parents=True)
    for name in ("ca.crt", "vehicle.crt", "vehicle.key"):
        shutil.copy(folder / "all-certs" / name, bundle / name)
    for role in ("ground", "controller", "driver"):
        shutil.copy(folder / "all-keys" / f"{role}.key", bundle / "keys" / f"{role}.key")
    return bundle


REALTIME_LINES = ("CPUSchedulingPolicy=fifo", "LimitMEMLOCK=infinity",
                  "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK", "User=blimp")
ONBOARD = tuple(u for u in VEHICLE_UNITS if u.endswith(".service"))


def _assert_real_time(system: Path, unit: str) -> None:
    """The unit as installed carries what `blimp bench rt` measured (README, Benchmarks)."""
    from lab.bench.units import parse_service

    text = (system / unit).read_text()
    for line in REALTIME_LINES:
        assert line in text.splitlines(), f"{unit}: {line}"
    settings = parse_service(text)
    assert settings.priority is not None and 1 <= settings.priority <= 99
    words = list(settings.exec_start)
    assert words[words.index("--realtime") + 1] == "gc,mlock", unit


@pytest.mark.timeout(60)
def test_vehicle_units_with_their_real_time_settings_verify_clean(tmp_path):
    _analyzer()
    system = tmp_path / "etc" / "systemd" / "system"
    system.mkdir(parents=True)
    for unit in VEHICLE_UNITS:
        shutil.copy(UNITS / unit, system / unit)
    for unit in ONBOARD:
        _assert_real_time(system, unit)
    blimp = tmp_path / "opt" / "blimp" / "venv" / "bin" / "blimp"
    blimp.parent.mkdir(parents=True)
    blimp.write_text("#!/bin/sh\nexit 0\n")
    blimp.chmod(0o755)
    result = _verify(tmp_path, VEHICLE_UNITS)
    assert result.returncode == 0 and result.stderr.strip() == "", result.stderr


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_vehicle_install_staged_then_verified(tmp_path):
    _analyzer()
    root = tmp_path / "sbc"
    credentials = vehicle_credentials(tmp_path)
    result = subprocess.run(
        ["bash", str(REPO / "deploy" / "sbc" / "install.sh"), "--root", str(root),
         "--ground-address", "10.1.2.3", "--radio-interface", "wlp1s0", "--vehicle-id", "sbc7",
         "--credentials", str(credentials)],
        capture_output=True, text=True, timeout=200, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stdout + result.stderr
    etc = root / "etc" / "blimp"
    env_file = (etc / "blimp.env").read_text()
    assert env_file.count("BLIMP_VEHICLE_ID=sbc7") == 1
    assert "BLIMP_KEYS=/etc/blimp/keys" in env_file and "INSECURE" not in env_file
    router = (etc / "vehicle-router.json5").read_text()
    assert "tls/10.1.2.3:7447" in router and '"wlp1s0"' in router and "wlan0" not in router
    assert '"/etc/blimp/certs/vehicle.key"' in router and "deploy/certs" not in router
    # The vehicle holds its own certificate and key and the CA's certificate, no other key.
    assert sorted(p.name for p in (etc / "certs").iterdir()) == ["ca.crt", "vehicle.crt",
                                                                  "vehicle.key"]
    assert sorted(p.name for p in (etc / "keys").iterdir()) == ["controller.key", "driver.key",
                                                                 "ground.key"]
    for secret in (etc / "certs" / "vehicle.key", *(etc / "keys").iterdir()):
        assert secret.stat().st_mode & 0o077 == 0, secret
    import zenoh

    zenoh.Config.from_file(str(etc / "vehicle-router.json5"))  # still a valid config
    # One vehicle file with the physics and the wiring: each reader takes its part.
    from services.common.vehicle import VehicleParams, load_vehicle_params
    from services.driver.hardware.config import HardwareConfig, load_hardware_config

    assert load_vehicle_params(etc / "vehicle.toml") == VehicleParams()
    assert load_hardware_config(etc / "vehicle.toml") == HardwareConfig()
    assert "[hardware]" in (etc / "vehicle.toml").read_text()
    system = root / "etc" / "systemd" / "system"
    assert (system / "multi-user.target.wants" / "blimp-vehicle.target").is_symlink()
    wants = {p.name for p in (system / "blimp-vehicle.target.wants").iterdir()}
    assert wants == set(VEHICLE_UNITS) - {"blimp-vehicle.target"}

    verified = _verify(root, VEHICLE_UNITS)
    assert verified.returncode == 0 and verified.stderr.strip() == "", verified.stderr
    for unit in ONBOARD:  # installed as measured, no default-scheduling drop-in
        _assert_real_time(system, unit)
        assert not (system / f"{unit}.d").exists()

    # The installed venv is the vehicle's: the services run, the ground tools say what is missing.
    blimp = root / "opt" / "blimp" / "venv" / "bin" / "blimp"
    ok = subprocess.run([str(blimp), "topics"], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "pilot/command" in ok.stdout, ok.stderr
    missing = subprocess.run([str(blimp), "telemetry"], capture_output=True, text=True,
                             timeout=60, cwd=tmp_path)
    assert missing.returncode == 2
    assert missing.stderr.strip() == ("error: blimp telemetry needs the 'ground' extra "
                                      "(rerun-sdk is not installed): pip install "
                                      "'blimp-assist[ground]'"), missing.stderr
    site = next((root / "opt" / "blimp" / "venv" / "lib").glob("python3*/site-packages"))
    assert not any((site / m).exists() for m in ("rerun", "pygame", "matplotlib", "datafusion"))
    assert (site / "smbus2").exists()

    # A second run keeps the operator's edited configuration; with --no-realtime it adds a
    # drop-in per onboard unit back to the default scheduler, and the units still verify clean.
    (etc / "blimp.env").write_text("BLIMP_VEHICLE_ID=edited\n")
    again = subprocess.run(
        ["bash", str(REPO / "deploy" / "sbc" / "install.sh"), "--root", str(root), "--no-enable",
         "--credentials", str(credentials), "--no-realtime"],
        capture_output=True, text=True, timeout=200, stdin=subprocess.DEVNULL)
    assert again.returncode == 0, again.stderr
    assert (etc / "blimp.env").read_text() == "BLIMP_VEHICLE_ID=edited\n"
    assert "kept" in again.stdout
    assert "units at default scheduling" in again.stdout
    for unit in ONBOARD:
        dropin = (system / f"{unit}.d" / "default-scheduling.conf").read_text()
        assert "CPUSchedulingPolicy=other" in dropin.splitlines()
    verified = _verify(root, VEHICLE_UNITS)
    assert verified.returncode == 0 and verified.stderr.strip() == "", verified.stderr


@pytest.mark.parametrize("args,reason", [
    (["--role", "sbc"], "--role sbc: use vehicle or ground"),
    (["--vehicle-id", "Bad Id"], "--vehicle-id Bad Id"),
    (["--ground-address", "a;rm -rf /"], "--ground-address"),
    (["--bogus"], "unknown option --bogus"),
    (["--ground-address", "10.0.0.1"], "the vehicle needs --credentials DIR"),
    (["--credentials", "/nonexistent"], "no ca.crt"),
    (["--role", "ground", "--credentials", "/x"], "--credentials is for the vehicle"),
])
def test_install_refuses_bad_options_in_one_line(args, reason, tmp_path):
    result = subprocess.run(["bash", str(REPO / "deploy" / "sbc" / "install.sh"),
                             "--root", str(tmp_path), *args],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and reason in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "opt").exists()  # refused before touching anything


def test_vehicle_router_keeps_loop_onboard_in_the_shipped_config():
    text = (REPO / "deploy" / "zenoh" / "vehicle-router.json5").read_text()
    assert '"blimp/*/imu"' in text and '"blimp/*/motors/**"' in text
    assert json.dumps("wlan0") in text


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_ground_install_provisions_the_secure_link(tmp_path):
    """The ground install makes the deployment's CA, certificates and role keys; the CA key
    stays there; the vehicle's key and the controller's and driver's keys leave the ground's
    folders for the one bundle the vehicle install takes."""
    import zenoh

    root = tmp_path / "ground"
    result = subprocess.run(
        ["bash", str(REPO / "deploy" / "sbc" / "install.sh"), "--root", str(root), "--role",
         "ground", "--ground-address", "10.9.8.7", "--no-enable"],
        capture_output=True, text=True, timeout=280, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stdout + result.stderr
    etc = root / "etc" / "blimp"
    assert "BLIMP_KEYS=/etc/blimp/keys" in (etc / "blimp.env").read_text()
    certs = {p.name for p in (etc / "certs").iterdir()}
    assert {"ca.crt", "ca.key", "router.crt", "router.key", "ground.key",
            "telemetry.key"} <= certs and "vehicle.key" not in certs
    assert sorted(p.name for p in (etc / "keys").iterdir()) == ["ground.key", "telemetry.key"]
    bundle = etc / "vehicle-credentials"
    assert sorted(str(p.relative_to(bundle)) for p in bundle.rglob("*") if p.is_file()) == [
        "ca.crt", "keys/controller.key", "keys/driver.key", "keys/ground.key", "vehicle.crt",
        "vehicle.key"]
    for secret in (*(etc / "keys").iterdir(), *(bundle / "keys").iterdir(),
                   bundle / "vehicle.key", etc / "certs" / "ca.key"):
        assert secret.stat().st_mode & 0o077 == 0, secret
    router = (etc / "router.json5").read_text()
    assert "enable_mtls: true" in router and '"/etc/blimp/certs/router.key"' in router
    for client in ("ground-client.json5", "telemetry-client.json5"):
        text = (etc / client).read_text()
        assert "tls/127.0.0.1:7447" in text and "/etc/blimp/certs/" in text, client
        zenoh.Config.from_file(str(etc / client))
    san = subprocess.run(["openssl", "x509", "-noout", "-ext", "subjectAltName", "-in",
                          str(etc / "certs" / "router.crt")], capture_output=True, text=True,
                         timeout=10)
    assert "10.9.8.7" in san.stdout, san.stdout  # the address the vehicle connects to
    assert "telemetry-client.json5" in (UNITS / "blimp-telemetry.service").read_text()
